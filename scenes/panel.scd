# Soft shadows: a large square panel light (side 2.6, tilted 40 degrees) over a clay ball, a jade egg and a mirror ball; each shadow is sharp where its object touches the floor and blurs with distance.
(Material clay (color .85 .45 .3) (ma .3) (ml .75) (ms .3) (msp 30) (msm 0) (mr 0))
(Material jade (color .3 .75 .55) (ma .3) (ml .65) (ms .5) (msp 80) (msm .5) (mr 0))
(Material silver (color .9 .9 .92) (ma .05) (ml .1) (ms .6) (msp 200) (msm 0) (mr .8))
(Material plaster (color .85 .83 .8) (ma .3) (ml .8) (ms 0) (msp 1) (msm 0) (mr 0))
(Material stone (color .55 .6 .7) (ma .3) (ml .8) (ms 0) (msp 1) (msm 0) (mr 0))

(Sphere ball (radius 1) (material clay))
(Sphere egg (radius 1) (material jade))
(Sphere mirror (radius 1) (material silver))
(Sphere ground (radius 1000) (material plaster))
(Sphere wall (radius 1000) (material stone))

(Light amb (type 0) (color .12 .12 .13))
# The panel: a square of side 2.6 in its own x-z plane (horizontal), sampled at
# --light-samples points (16 by default), each a point light of a sixteenth of its colour.
(Light panel (type 3) (color 4.6 4.4 4.1) (falloff 1) (deaddistance .5) (size 2.6))

(Camera eye (l -1) (r 1) (b -1) (t 1) (n 2.3))

(G world
    (I cam eye (R -28 1 0 0) (T 0 4.6 -1))
    (I a amb)
    # Tilted 40 degrees about z to lean towards the objects, up and to the left of them,
    # nearer the camera than they are: the shadows fall back and to the right.
    (I p panel (R -40 0 0 1) (T -3.6 2.6 -5.5))
    (I floor ground (T 0 -1000 -8))
    (I back wall (T 0 0 -1010.8))   # its face at z = -10.8, close enough to catch shadows
    (I b ball (S .75 .75 .75) (T -1.3 .75 -8.2))
    (I e egg (S .4 1 .4) (R -20 0 0 1) (T 1.4 1 -9.4))
    (I m mirror (S .55 .55 .55) (T 0 .55 -6.9)))
(Render world)
