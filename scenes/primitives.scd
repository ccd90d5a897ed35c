# Every primitive of contract section 9: a mirror torus, a glass lens magnifying stripes on the floor, a cylinder, a cone, a clipped hyperboloid (a quadric) and a gallery of superquadrics with exponents e, n in {0.2, 1, 2}.
(Material mirror (color .9 .9 .95) (ma .1) (ml .2) (ms .7) (msp 300) (msm 0) (mr .7))
(Material glass (color .95 .97 1) (ma 0) (ml .03) (ms .8) (msp 300) (msm 0) (mr .06) (mt .88) (mtn 1.5))
(Material plaster (color .85 .83 .8) (ma .3) (ml .7) (ms 0) (msp 1) (msm 0) (mr 0))
(Material stone (color .55 .6 .7) (ma .3) (ml .8) (ms 0) (msp 1) (msm 0) (mr 0))
(Material ink (color .12 .12 .16) (ma .3) (ml .7) (ms .1) (msp 10) (msm 0) (mr 0))
(Material red (color .85 .25 .2) (ma .3) (ml .65) (ms .4) (msp 40) (msm 0) (mr 0))
(Material blue (color .2 .35 .85) (ma .3) (ml .65) (ms .4) (msp 40) (msm 0) (mr 0))
(Material teal (color .15 .65 .65) (ma .3) (ml .65) (ms .4) (msp 60) (msm .5) (mr 0))
(Material gold (color .9 .7 .3) (ma .25) (ml .6) (ms .6) (msp 80) (msm .8) (mr .15))

(Sphere ground (radius 1000) (material plaster))
(Sphere backdrop (radius 1000) (material stone))
(Torus ring (major 1) (minor .3) (material mirror))
(Lens loupe (radius 1.6) (width .55) (material glass))
(Cylinder stripe (radius .05) (bottom -1.6 0 0) (top 1.6 0 0) (material ink))
(Cylinder can (radius .45) (bottom 0 0 0) (top 0 1.3 0) (material red))
(Cone spike (radius .5) (bottom 0 0 0) (top 0 1.5 0) (material blue))
# A hyperboloid of one sheet, x^2 - y^2 + z^2 = 0.25, clipped to |y| <= 1: open at both ends.
(Quadric waist (coeffs 1 -1 1 0 0 0 0 0 0 -.25) (bounds -1.2 -1 -1.2 1.2 1 1.2) (material teal))
(Superquadric sq_a (exponents .2 .2) (material gold))
(Superquadric sq_b (exponents 1 .2) (material gold))
(Superquadric sq_c (exponents 2 .2) (material gold))
(Superquadric sq_d (exponents .2 1) (material gold))
(Superquadric sq_e (exponents 1 1) (material gold))
(Superquadric sq_f (exponents 2 1) (material gold))
(Superquadric sq_g (exponents .2 2) (material gold))
(Superquadric sq_h (exponents 1 2) (material gold))
(Superquadric sq_i (exponents 2 2) (material gold))

(Light amb (type 0) (color .15 .15 .16))
(Light sun (type 1) (color .45 .42 .4))
(Light lamp (type 2) (color 9 8.6 8) (falloff 1) (deaddistance 1))

(Camera eye (l -1) (r 1) (b -1) (t 1) (n 1.8))

# The stripes: thin ink rods across the floor under the lens, like lines of text.
(G stripes
    (I s0 stripe (T 0 .05 -.8)) (I s1 stripe (T 0 .05 -.5)) (I s2 stripe (T 0 .05 -.2))
    (I s3 stripe (T 0 .05 .1)) (I s4 stripe (T 0 .05 .4)) (I s5 stripe (T 0 .05 .7)))

# The gallery, e across (left to right), n from back to front; scaled by 0.45 where it
# is placed, each one stands on the floor, 0.18 from its neighbours.
(G gallery
    (I ga sq_a (T -2.4 0 2.4)) (I gb sq_b (T 0 0 2.4)) (I gc sq_c (T 2.4 0 2.4))
    (I gd sq_d (T -2.4 0 0)) (I ge sq_e (T 0 0 0)) (I gf sq_f (T 2.4 0 0))
    (I gg sq_g (T -2.4 0 -2.4)) (I gh sq_h (T 0 0 -2.4)) (I gi sq_i (T 2.4 0 -2.4)))

(G world
    (I cam eye (R -32 1 0 0) (T 0 5.2 4.2))
    (I a amb) (I s sun (R -60 1 0 0) (R 25 0 1 0)) (I l lamp (T -3 6 3))
    (I floor ground (T 0 -1000 0))
    (I back backdrop (T 0 0 -1009))
    (I st stripes (T 0 0 -1.2))
    # The lens lies flat (its axis, z, turned to vertical) just above the stripes.
    (I lens loupe (R 90 1 0 0) (T 0 .5 -1.2))
    (I torus ring (R 20 1 0 0) (T -2.6 .75 -2.2))
    (I cyl can (T -2.9 0 -4.6))
    (I cone spike (T -1.7 0 -5.2))
    (I hyp waist (S .6 .6 .6) (T 2.9 .6 -1.4))
    (I gal gallery (S .45 .45 .45) (T 2.2 .45 -4.6)))
(Render world)
