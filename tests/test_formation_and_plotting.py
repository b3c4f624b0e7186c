"""The V-formation offsets and the vehicle glyphs."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from thesislib import formation, plotting


def test_v_formation_is_symmetric_and_evenly_spaced():
    offsets = formation.v_formation_offsets(5, spacing=2.0, half_angle=np.pi / 4)
    np.testing.assert_allclose(offsets[0], 0.0)
    np.testing.assert_allclose(offsets[1], [-offsets[2][0], -offsets[2][1]] * np.array([-1, 1]))
    np.testing.assert_allclose(np.linalg.norm(offsets[1:], axis=1), [2, 2, 4, 4])
    assert np.all(offsets[1:, 0] < 0)
    with pytest.raises(ValueError, match="n_vehicles"):
        formation.v_formation_offsets(0)


@pytest.mark.parametrize(("drawer", "directional"), [
    (plotting.draw_unicycle, True), (plotting.draw_car, True), (plotting.draw_disk, False)])
def test_glyphs_are_placed_at_the_configuration(drawer, directional):
    fig, ax = plotting.new_figure()
    drawer(ax, (2.0, -1.0, np.pi / 3))
    vertices = np.vstack([p.get_xy() for p in ax.patches if hasattr(p, "get_xy")])
    centre = vertices.mean(axis=0)
    assert np.hypot(*(centre - [2.0, -1.0])) < 1.0
    # The glyph points along theta: it reaches further ahead of the reference point than
    # behind it (the disk is symmetric about its contact point).
    ahead = (vertices - [2.0, -1.0]) @ [np.cos(np.pi / 3), np.sin(np.pi / 3)]
    assert (ahead.max() > -ahead.min() + 0.1) == directional
    plt.close(fig)


def test_animation_embeds_its_frames_in_the_page():
    from thesislib import plotting as plotting_module

    t = np.linspace(0.0, 2.0, 21)
    poses = np.column_stack([t, np.sin(t), np.cos(t)])
    dots = np.column_stack([-t, t])
    html = plotting_module.animate_motion([poses, dots], t, frames=5, circle_radius=0.2).data
    assert html.count("data:image/jpeg;base64") == 5          # one embedded frame per frame
    assert "http" not in html and "font-awesome" not in html   # nothing fetched: offline
    with pytest.raises(ValueError, match="trajectories"):
        plotting_module.animate_motion([poses[:-1]], t)
    with pytest.raises(ValueError, match="frames"):
        plotting_module.animate_motion([poses], t, frames=1)
    with pytest.raises(ValueError, match="colors"):
        plotting_module.animate_motion([poses, dots], t, colors=["red"])
