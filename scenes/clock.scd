# Expressions and time: {..} values in t (--time T) and dgr; a hand sweeps round the dial as t goes from 0 to 60.
(Material face (color .9 .9 .85) (ma .25) (ml .7) (ms .2) (msp 20) (msm 0) (mr 0))
(Material hand (color .8 .15 .1) (ma .2) (ml .6) (ms .6) (msp 60) (msm .5) (mr .2))
(Material tick (color .15 .15 .2) (ma .3) (ml .5) (ms .3) (msp 30) (msm 0) (mr 0))

(Sphere dial (radius 1) (material face))
(Sphere knob (radius 1) (material hand))
(Sphere mark (radius 1) (material tick))

(Light amb (type 0) (color .3 .3 .3))
(Light key (type 2) (color 5 5 5) (falloff 1) (deaddistance 2))

(Camera eye (l -.6) (r .6) (b -.6) (t .6) (n 2))

(G ticks
    (I h12 mark (S .12 .12 .12) (T 0 2.2 0))
    (I h3 mark (S .12 .12 .12) (T 2.2 0 0))
    (I h6 mark (S .12 .12 .12) (T 0 -2.2 0))
    (I h9 mark (S .12 .12 .12) (T -2.2 0 0)))

(G clock
    (I d dial (S 2.6 2.6 .2))
    (I marks ticks (T 0 0 .25))
    # One turn a minute: -6 degrees per second, clockwise seen from the front.
    (I seconds knob (S .07 1.1 .07) (T 0 1 .35) (R {-6 * t} 0 0 1))
    (I hub knob (S .18 .18 .18) (T 0 0 .35))
    (I bob knob (S .2 .2 .2) (T {1.9 * sin(6 * t * dgr)} {1.9 * cos(6 * t * dgr)} .35)))

(G world
    (I cam eye)
    (I a amb)
    (I k key (T 3 4 3))
    (I c clock (T 0 0 -9)))
(Render world)
