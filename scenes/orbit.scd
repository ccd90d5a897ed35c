# An animation: {..} values in t; as t goes from 0 to 1 the planet goes once round the sun
# and its moon four times round the planet, e.g.
#   python -m raytracer scenes/orbit.scd orbit.gif --frames 0:1:48 --size 160x160
(Material sun (color 1 .75 .3) (ma .8) (ml .4) (ms .3) (msp 20) (msm 0) (mr 0))
(Material planet (color .25 .45 .95) (ma .15) (ml .8) (ms .6) (msp 60) (msm .4) (mr .1))
(Material moon (color .75 .75 .7) (ma .15) (ml .8) (ms .1) (msp 10) (msm 0) (mr 0))
(Material floor (color .45 .45 .5) (ma .25) (ml .6) (ms .3) (msp 30) (msm 0) (mr .35))

(Sphere ball (radius 1) (material sun))
(Sphere world_ball (radius 1) (material planet))
(Sphere moon_ball (radius 1) (material moon))
(Sphere ground (radius 100) (material floor))

(Light amb (type 0) (color .3 .3 .3))
(Light key (type 2) (color 6 6 6) (falloff 1) (deaddistance 2))
(Light fill (type 1) (color .3 .3 .35))

(Camera eye (l -.5) (r .5) (b -.5) (t .5) (n 1.2))

# The moon circles the planet four times per orbit, tilted a little.
(G planet_and_moon
    (I p world_ball (S .6 .6 .6))
    (I m moon_ball (S .2 .2 .2)
        (T {1.1 * cos(4 * 360 * t * dgr)} {.25 * sin(4 * 360 * t * dgr)} {1.1 * sin(4 * 360 * t * dgr)})))

(G system
    (I s ball)
    (I orbiting planet_and_moon (T {3.2 * cos(360 * t * dgr)} 0 {3.2 * sin(360 * t * dgr)})))

(G world
    (I cam eye (R -18 1 0 0) (T 0 3.2 0))
    (I a amb)
    (I k key (T 2 6 -6))
    (I f fill (R -60 1 0 0))
    (I sol system (T 0 0 -10))
    (I g ground (T 0 -101.2 -10)))
(Render world)
