"""From rays to pixels: camera rays, the effects plan, the Phong terms, the loop, the film."""
