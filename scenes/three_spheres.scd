# Three spheres under each kind of light: ambient, a directional light and a point light with 1/(d + 0.5)^1.5 falloff.
(Material blue (color .3 .45 .9) (ma .15) (ml .6) (ms .4) (msp 80) (msm .8) (mr 0))
(Material coral (color .95 .45 .35) (ma .15) (ml .7) (ms .3) (msp 20) (msm 0) (mr 0))
(Material lime (color .55 .85 .3) (ma .2) (ml .6) (ms .5) (msp 4) (msm .5) (mr 0))

(Sphere big (radius 2) (material blue))
(Sphere mid (radius 1.4) (material coral))
(Sphere small (radius .8) (material lime))

(Light sky (type 0) (color .35 .35 .4))
(Light sun (type 1) (color .7 .65 .55))
(Light bulb (type 2) (color 6 5 4) (falloff 1.5) (deaddistance .5))

(Camera eye (l -1) (r 1) (b -1) (t 1) (n 2.5))

(G world
    (I cam eye)
    (I ambient sky)
    (I sunlight sun (R -35 1 0 0) (R 30 0 1 0))   # light from the upper right, behind the camera
    (I lamp bulb (T -1 3 -6))
    (I s1 big (T -1.6 -.6 -11))
    (I s2 mid (T 1.9 .4 -9))
    (I s3 small (T .3 -1.4 -7)))
(Render world)
