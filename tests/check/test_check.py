"""python -m raytracer.check: verdicts, the mistakes named, the indistinguishable ones.

Planted mistakes come from two sources: this renderer's own ``--mistake`` renders, and for
the acne of ``no-ray-offset`` (a pattern of noise whose pixels depend on rounding) from
another implementation of it that starts spawned rays slightly inside or outside the surface.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import raytracer
from raytracer.accel.aggregate import Aggregate
from raytracer.check import check
from raytracer.integrator.mistakes import NAMES
from raytracer.io.images import to_8bit
from raytracer.jobs.render import prepare_job, render_job_tile, tile_grid

DATA = Path(__file__).parents[1] / "data" / "mistakes"
SIZE = (48, 48)


@pytest.fixture(scope="module")
def showcase():
    return raytracer.flatten(raytracer.load_scene(DATA / "showcase.scd"))


@pytest.fixture(scope="module")
def plain():
    return raytracer.flatten(raytracer.load_scene(DATA / "plain.scd"))


def rendered(world, **options) -> np.ndarray:
    return to_8bit(raytracer.render(world, size=SIZE, **options))


def test_the_correct_render_passes_with_no_mistake(showcase):
    result = check(showcase, rendered(showcase))
    assert result.verdict == "pass" and result.passed
    assert result.mistakes == []
    assert result.difference.pixels_off_count == 0


def test_a_few_pixels_off_by_one_level_or_more_still_pass(showcase):
    image = rendered(showcase).astype(int)
    image[::7, ::5] += 1  # one level everywhere on a lattice: within the tolerance
    image[0, :4] += 40  # four pixels off: the allowance of a 48x48 image
    assert check(showcase, np.clip(image, 0, 255).astype(np.uint8)).passed
    image[1, 0] += 40
    assert not check(showcase, np.clip(image, 0, 255).astype(np.uint8)).passed


@pytest.mark.parametrize("name", NAMES)
def test_a_planted_mistake_fails_and_is_named_first(showcase, name):
    result = check(showcase, rendered(showcase, mistake=name))
    assert result.verdict == "fail"
    assert result.mistakes[0].name == name
    assert result.mistakes[0].score > 0.9
    assert name not in result.indistinguishable


class Inside(Aggregate):
    """Another no-ray-offset: spawned rays start a fraction of the error band off the surface."""

    fraction = 0.0

    def surface(self, rays, hits):
        at = super().surface(rays, hits)
        return replace(at, band=self.fraction * at.band, convex=np.zeros(at.size, bool))


@pytest.mark.parametrize("fraction", [-1.0, -1e-3, 1e-3])
def test_acne_of_another_implementation_is_named_no_ray_offset(showcase, fraction):
    settings = raytracer.RenderSettings(size=SIZE)
    job = prepare_job(showcase, settings)
    aggregate = type("Shifted", (Inside,), {"fraction": fraction})(job.world)
    job = replace(job, aggregate=aggregate)
    image = np.zeros((SIZE[1], SIZE[0], 3))
    for tile in tile_grid(settings):
        _, images, _ = render_job_tile(job, tile)
        image[tile.y0 : tile.y0 + tile.height, tile.x0 : tile.x0 + tile.width] = images["beauty"]
    result = check(showcase, to_8bit(image))
    assert not result.passed
    assert result.mistakes[0].name == "no-ray-offset"


def test_small_rounding_differences_do_not_change_the_ranking(showcase):
    # Another implementation of a mistake rounds differently: +-1 level of noise.
    rng = np.random.default_rng(3)
    for name in ("no-ambient", "blinn-specular", "gamma-encoded"):
        image = rendered(showcase, mistake=name).astype(int) + rng.integers(-1, 2, (48, 48, 3))
        result = check(showcase, np.clip(image, 0, 255).astype(np.uint8))
        assert result.mistakes[0].name == name


def test_mistakes_that_cannot_show_are_indistinguishable_and_never_ranked(plain):
    result = check(plain, rendered(plain, mistake="no-shadows"))
    assert result.mistakes[0].name == "no-shadows"
    hidden = set(result.indistinguishable)
    # No mirror, no directional light, no ellipsoid, no highlight in this scene.
    assert {
        "no-reflection",
        "directional-reversed",
        "normals-not-inverse-transpose",
        "blinn-specular",
        "specular-always-white",
    } <= hidden
    assert not hidden & {c.name for c in result.mistakes}
    # An invisible mistake's own render is the contract's: it passes.
    assert check(plain, rendered(plain, mistake="no-reflection")).passed


def test_no_falloff_is_found_in_either_reading_for_area_lights(plain):
    from raytracer.check.diagnose import score
    from raytracer.core.settings import RenderSettings
    from raytracer.integrator import mistakes

    text = (DATA / "plain.scd").read_text()
    lamp = "(Light lamp (type 2) (color 3 3 3) (falloff 1) (deaddistance 1))"
    dim = "(Light lamp (type 2) (color 1 1 1) (falloff 1) (deaddistance 1))"
    panel = " (Light panel (type 3) (color 4 4 4) (falloff 2) (size 1))"
    text = text.replace(lamp, dim + panel).replace("(I l lamp", "(I p panel (T -2 3 -3)) (I l lamp")
    world = raytracer.flatten(raytracer.parse_scene(text))
    settings = RenderSettings(size=SIZE, light_samples=4)
    # The entry's other reading: area lights keep their falloff.
    other = mistakes.no_falloff_except_area(world, settings)
    first = rendered(world, light_samples=4, mistake="no-falloff")
    assert score(rendered(other, light_samples=4), rendered(world, light_samples=4), first) < 0
    for image in (
        rendered(world, light_samples=4, mistake="no-falloff"),
        rendered(other, light_samples=4),
    ):
        result = check(world, image, light_samples=4)
        assert result.mistakes[0].name == "no-falloff" and result.mistakes[0].score > 0.9


def test_float_images_are_checked_as_their_8_bit_output(showcase):
    correct = raytracer.render(showcase, size=SIZE)
    assert check(showcase, correct).passed
    result = check(showcase, raytracer.render(showcase, size=SIZE, mistake="gamma-encoded"))
    assert result.mistakes[0].name == "gamma-encoded"


def test_the_term_fit_reads_a_doubled_highlight(showcase):
    terms = raytracer.render_terms(showcase, size=SIZE)
    student = sum(terms[n] for n in ("ambient", "diffuse", "reflection", "refraction"))
    student = student + 2.0 * terms["specular"]
    result = check(showcase, student)
    assert result.terms.scales["specular"] == pytest.approx(2.0, abs=1e-6)
    assert result.terms.explained == pytest.approx(1.0, abs=1e-9)
    assert "specular x2.00" in result.terms.summary()


def test_the_residual_of_a_highlight_bug_sits_on_the_highlights(showcase):
    result = check(showcase, rendered(showcase, mistake="blinn-specular"))
    where, (share, area) = next(iter(result.terms.residual_at.items()))
    assert where == "specular" and share > 0.5 and area < 0.1
    assert "on the specular term" in result.terms.summary()


def test_a_size_other_than_the_asked_one_is_refused(showcase):
    from raytracer.check import UnusableImage

    with pytest.raises(UnusableImage, match="48x48"):
        check(showcase, rendered(showcase), size=(64, 64))
