# Ellipsoids from scaled, rotated and sheared unit spheres (S, R and Xform), with nested groups composing parent x child.
(Material clay (color .85 .55 .4) (ma .15) (ml .7) (ms .35) (msp 30) (msm .2) (mr 0))
(Material jade (color .3 .75 .55) (ma .15) (ml .6) (ms .6) (msp 90) (msm .6) (mr 0))
(Material slate (color .45 .5 .6) (ma .2) (ml .7) (ms .1) (msp 8) (msm 0) (mr 0))

(Sphere ball (radius 1) (material clay))
(Sphere gem (radius 1) (material jade))
(Sphere ground (radius 1) (material slate))

(Light fill (type 0) (color .3 .3 .3))
(Light key (type 1) (color .8 .8 .75))
(Light rim (type 2) (color 3 3 3.5) (falloff 1) (deaddistance 1))

(Camera eye (l -.8) (r .8) (b -.6) (t .6) (n 2))

# A flattened, tilted disc of "petals" around an axis.
(G petal (I p gem (S 1.2 .25 .45) (T 1.5 0 0)))
(G flower
    (I p0 petal)
    (I p1 petal (R 72 0 0 1))
    (I p2 petal (R 144 0 0 1))
    (I p3 petal (R 216 0 0 1))
    (I p4 petal (R 288 0 0 1)))

(G world
    (I cam eye)
    (I a fill)
    (I k key (R -40 1 0 0) (R -25 0 1 0))
    (I r rim (T 4 4 -4))
    (I floor ground (S 40 .05 40) (T 0 -2 -12))
    (I egg ball (S .9 1.4 .9) (R 25 0 0 1) (T -3 -.5 -12))
    (I f flower (R -60 1 0 0) (T 1.5 .2 -12))
    # A shear no T/S/R chain can make: x picks up half of y.
    (I leaning ball (S .5 .8 .5) (Xform 1 .5 0 2.6   0 1 0 -1.2   0 0 1 -9   0 0 0 1)))
(Render world)
