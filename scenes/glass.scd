# Glass: a ball (mtn 1.5) and a denser egg (mtn 2.4, total internal reflection) turn a checkered wall upside down; their shadows are dimmed, not black.
(Material glass (color .92 .96 1) (ma 0) (ml .03) (ms .8) (msp 250) (msm 0) (mr .08) (mt .85) (mtn 1.5))
(Material crystal (color .95 .9 1) (ma 0) (ml .03) (ms .9) (msp 400) (msm 0) (mr .1) (mt .85) (mtn 2.4))
(Material chalk (color .95 .92 .85) (ma .3) (ml .7) (ms .1) (msp 20) (msm 0) (mr 0))
(Material red (color .85 .25 .2) (ma .3) (ml .7) (ms .3) (msp 40) (msm 0) (mr 0))
(Material orange (color .92 .55 .15) (ma .3) (ml .7) (ms .3) (msp 40) (msm 0) (mr 0))
(Material yellow (color .9 .8 .25) (ma .3) (ml .7) (ms .3) (msp 40) (msm 0) (mr 0))
(Material green (color .3 .7 .35) (ma .3) (ml .7) (ms .3) (msp 40) (msm 0) (mr 0))
(Material teal (color .15 .6 .7) (ma .3) (ml .7) (ms .3) (msp 40) (msm 0) (mr 0))
(Material blue (color .2 .3 .8) (ma .3) (ml .7) (ms .3) (msp 40) (msm 0) (mr 0))
(Material sand (color .8 .75 .65) (ma .25) (ml .7) (ms .05) (msp 10) (msm 0) (mr 0))
(Material slate (color .3 .3 .36) (ma .4) (ml .5) (ms 0) (msp 1) (msm 0) (mr 0))
(Material plaster (color .75 .72 .7) (ma .3) (ml .7) (ms 0) (msp 1) (msm 0) (mr 0))

(Sphere ball (radius 1.3) (material glass))
(Sphere egg (radius 1) (material crystal))
(Sphere white (radius .5) (material chalk))
(Sphere r (radius .5) (material red))
(Sphere o (radius .5) (material orange))
(Sphere y (radius .5) (material yellow))
(Sphere g (radius .5) (material green))
(Sphere c (radius .5) (material teal))
(Sphere b (radius .5) (material blue))
(Sphere plane (radius 100000) (material sand))
(Sphere backing (radius 100000) (material slate))
(Sphere screen (radius 1) (material plaster))

(Light amb (type 0) (color .2 .2 .22))
(Light sun (type 1) (color .55 .5 .45))
(Light lamp (type 2) (color 9 9 8.5) (falloff 1) (deaddistance 1))

(Camera eye (l -1) (r 1) (b -1) (t 1) (n 2))

# The wall: rows of 33 touching spheres, white and coloured by turns, in colour bands from
# red (left) to blue (right), so that a lens that flips the picture shows it plainly. It is
# twice as wide as the view: the dense egg bends rays far to the side.
(G row_a
    (I k0 white (T -16 0 0)) (I k1 r (T -15 0 0)) (I k2 white (T -14 0 0)) (I k3 r (T -13 0 0))
    (I k4 white (T -12 0 0)) (I k5 r (T -11 0 0)) (I k6 white (T -10 0 0)) (I k7 r (T -9 0 0))
    (I k8 white (T -8 0 0)) (I k9 r (T -7 0 0)) (I k10 white (T -6 0 0)) (I k11 o (T -5 0 0))
    (I k12 white (T -4 0 0)) (I k13 o (T -3 0 0)) (I k14 white (T -2 0 0)) (I k15 y (T -1 0 0))
    (I k16 white (T 0 0 0)) (I k17 g (T 1 0 0)) (I k18 white (T 2 0 0)) (I k19 g (T 3 0 0))
    (I k20 white (T 4 0 0)) (I k21 c (T 5 0 0)) (I k22 white (T 6 0 0)) (I k23 b (T 7 0 0))
    (I k24 white (T 8 0 0)) (I k25 b (T 9 0 0)) (I k26 white (T 10 0 0)) (I k27 b (T 11 0 0))
    (I k28 white (T 12 0 0)) (I k29 b (T 13 0 0)) (I k30 white (T 14 0 0)) (I k31 b (T 15 0 0))
    (I k32 white (T 16 0 0)))
(G row_b
    (I k0 r (T -16 0 0)) (I k1 white (T -15 0 0)) (I k2 r (T -14 0 0)) (I k3 white (T -13 0 0))
    (I k4 r (T -12 0 0)) (I k5 white (T -11 0 0)) (I k6 r (T -10 0 0)) (I k7 white (T -9 0 0))
    (I k8 r (T -8 0 0)) (I k9 white (T -7 0 0)) (I k10 r (T -6 0 0)) (I k11 white (T -5 0 0))
    (I k12 o (T -4 0 0)) (I k13 white (T -3 0 0)) (I k14 y (T -2 0 0)) (I k15 white (T -1 0 0))
    (I k16 y (T 0 0 0)) (I k17 white (T 1 0 0)) (I k18 g (T 2 0 0)) (I k19 white (T 3 0 0))
    (I k20 c (T 4 0 0)) (I k21 white (T 5 0 0)) (I k22 c (T 6 0 0)) (I k23 white (T 7 0 0))
    (I k24 b (T 8 0 0)) (I k25 white (T 9 0 0)) (I k26 b (T 10 0 0)) (I k27 white (T 11 0 0))
    (I k28 b (T 12 0 0)) (I k29 white (T 13 0 0)) (I k30 b (T 14 0 0)) (I k31 white (T 15 0 0))
    (I k32 b (T 16 0 0)))
(G wall
    (I h0 row_a (T 0 -1.5 0)) (I h1 row_b (T 0 -.5 0)) (I h2 row_a (T 0 .5 0)) (I h3 row_b (T 0 1.5 0))
    (I h4 row_a (T 0 2.5 0)) (I h5 row_b (T 0 3.5 0)) (I h6 row_a (T 0 4.5 0)) (I h7 row_b (T 0 5.5 0))
    (I h8 row_a (T 0 6.5 0)) (I h9 row_b (T 0 7.5 0)) (I h10 row_a (T 0 8.5 0)))

(G world
    (I cam eye)
    (I a amb)
    # The sun comes from above, behind and to the right; the lamp from the upper left.
    (I s sun (R -35 1 0 0) (R 35 0 1 0))
    (I l lamp (T -5 5 -5))
    (I floor plane (T 0 -100002 -10))
    (I back backing (T 0 0 -100017))
    (I checks wall (T 0 0 -16))
    # Something behind the camera for the glass to show, low enough to leave the sun in.
    (I front screen (S 40 8 1) (T 0 -2 14))
    (I lens ball (T -1.8 -.7 -8))
    (I drop egg (S .9 1.5 .9) (T 1.9 -.5 -7.5)))
(Render world)
