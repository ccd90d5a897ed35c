# A room whose walls are six spheres of radius 1e5 (as in the course's scene4/5): huge coordinates, lit seams, a mirror ball.
(Material white (color .8 .8 .78) (ma .3) (ml .7) (ms .05) (msp 20) (msm 0) (mr 0))
(Material red (color .8 .25 .2) (ma .3) (ml .7) (ms .05) (msp 20) (msm 0) (mr 0))
(Material green (color .25 .7 .3) (ma .3) (ml .7) (ms .05) (msp 20) (msm 0) (mr 0))
(Material mirror (color .9 .9 .9) (ma 0) (ml .05) (ms .5) (msp 300) (msm 0) (mr .85))
(Material chalk (color .9 .85 .6) (ma .25) (ml .75) (ms .3) (msp 40) (msm .2))

(Sphere wall (radius 100000) (material white))
(Sphere left (radius 100000) (material red))
(Sphere right (radius 100000) (material green))
(Sphere ball (radius 2.2) (material mirror))
(Sphere egg (radius 1.6) (material chalk))

(Light amb (type 0) (color .15 .15 .15))
(Light lamp (type 2) (color 12 12 11) (falloff 1) (deaddistance .5))

(Camera eye (l -1) (r 1) (b -1) (t 1) (n 2.2))

(G world
    (I cam eye)
    (I a amb)
    (I l lamp (T 0 6.5 -14))
    (I floor wall (T 0 -100008 -10))
    (I ceiling wall (T 0 100008 -10))
    (I back wall (T 0 0 -100030))
    (I front wall (T 0 0 100001))
    (I west left (T -100008 0 -10))
    (I east right (T 100008 0 -10))
    (I b ball (T -2.8 -5.8 -18))
    (I e egg (S 1 1.3 1) (T 3.2 -5.9 -14)))
(Render world)
