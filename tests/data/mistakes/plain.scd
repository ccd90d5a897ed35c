# A matte ball over a floor under a point lamp: no mirror, no glass, no ellipsoid, no directional
# light, no highlight, so several mistakes cannot show here (tests/check/).
(Material floor (color .8 .8 .7) (ma .3) (ml .6) (mr 0))
(Material clay (color .7 .4 .2) (ma .3) (ml .7) (mr 0))
(Sphere ground (radius 100) (material floor))
(Sphere ball (radius 1) (material clay))
(Light amb (type 0) (color .3 .3 .3))
(Light lamp (type 2) (color 3 3 3) (falloff 1) (deaddistance 1))
(Camera eye (l -.5) (r .5) (b -.5) (t .5) (n 1))
(G world
    (I cam eye)
    (I a amb)
    (I l lamp (T 2 4 -2))
    (I fl ground (T 0 -101 -6))
    (I b ball (T 0 0 -5.5)))
(Render world)
