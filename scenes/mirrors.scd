# Mirror bounces: a silver sphere between two facing mirror spheres shows each extra --depth as one more nested reflection.
(Material silver (color .9 .9 .9) (ma 0) (ml .05) (ms .6) (msp 200) (msm 0) (mr .9))
(Material gold (color 1 .75 .3) (ma .1) (ml .3) (ms .8) (msp 120) (msm 1) (mr .6))
(Material red (color .9 .2 .2) (ma .2) (ml .7) (ms .3) (msp 30) (msm 0) (mr 0))
(Material floor (color .7 .7 .7) (ma .25) (ml .6) (ms .2) (msp 10) (msm 0) (mr .25))

(Sphere s (radius 1) (material silver))
(Sphere g (radius 1) (material gold))
(Sphere r (radius 1) (material red))
(Sphere f (radius 1000) (material floor))

(Light amb (type 0) (color .25 .25 .25))
(Light key (type 2) (color 40 40 40) (falloff 2) (deaddistance 0))
(Light sun (type 1) (color .3 .3 .35))

(Camera eye (l -1) (r 1) (b -.75) (t .75) (n 2))

(G world
    (I cam eye (T 0 .5 0))
    (I a amb)
    (I k key (T 2 6 -3))
    (I d sun (R -60 1 0 0))
    (I ground f (T 0 -1001.5 -8))
    (I left g (S 2 2 2) (T -3.4 .5 -9))
    (I right g (S 2 2 2) (T 3.4 .5 -9))
    (I middle s (T 0 -.4 -8))
    (I ball r (S .6 .6 .6) (T 0 -.9 -6)))
(Render world)
