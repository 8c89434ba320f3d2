"""The 3D picture (hydromj.outputs.render): the ghost (visible when apart, a skin that never z-fights when not), the arm's rectangle
rendered over a cached background matching a full render, the default camera showing the cylinder, the
framing fitted to the arm's reach, shadows."""

from __future__ import annotations

import numpy as np

from hydromj.outputs import render
from hydromj.outputs.render import GHOST_RGBA, ArmRenderer, Replay, fit_view

from test_video import synthetic_run


def test_ghost_is_visible_where_the_error_is_large():
    renderer = ArmRenderer(Replay(), 320, 240, camera="front")
    q = np.array([0.0, 0.35, 0.9])
    off = q + np.array([0.5, -0.4, 0.5])  # a large tracking error
    bare = renderer.render(q).astype(int)
    same = renderer.render(q, q).astype(int)
    far = renderer.render(q, off).astype(int)
    on_arm = np.abs(same - bare).sum(axis=2) > 30  # a coinciding ghost only tints the arm itself
    changed = np.abs(far - bare).sum(axis=2) > 30
    assert (changed & ~on_arm).sum() > 150, (changed & ~on_arm).sum()  # an offset ghost shows beside the arm
    # where it shows, the ghost tints the frame toward its pale cyan
    mask = np.abs(far - bare).sum(axis=2) > 30
    tint = (far[mask] - bare[mask]).mean(axis=0)
    ghost = np.array(GHOST_RGBA[:3]) * 255
    assert np.dot(tint, ghost - ghost.mean()) > 0
    renderer.close()


def _mask(a, b, threshold=30):
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > threshold


def _without_pedestal() -> Replay:
    """The replay model with the pedestal (static: it has no ghost) invisible."""
    replay = Replay()
    replay.model.geom_rgba[replay.model.geom("pedestal").id, 3] = 0.0
    replay.model.geom_matid[replay.model.geom("pedestal").id] = -1
    return replay


def test_a_coinciding_ghost_tints_the_whole_arm_evenly_instead_of_z_fighting():
    with ArmRenderer(_without_pedestal(), 320, 240, camera="front") as r:
        q = np.array([0.2, 0.4, 0.8])
        background = r._render_background()
        bare = r.render(q)
        arm = _mask(bare, background)
        same = r.render(q, q)
        tinted = _mask(same, bare, 12)
        assert arm.sum() > 1000
        # every arm pixel is under the ghost's skin (z-fighting leaves a random part of them untinted)
        assert tinted[arm].mean() > 0.997, tinted[arm].mean()
        # and the skin does not flicker between nearly equal poses
        again = r.render(q + 1e-7, q - 1e-7)
        assert np.abs(again.astype(int) - same).max() <= 8


def test_the_skin_is_what_stops_the_z_fighting(monkeypatch):
    """Without the growth the same test fails: the ghost coincides with the arm and z-fights."""
    monkeypatch.setattr(render, "GHOST_GROWTH", (0.0, 0.0))
    with ArmRenderer(_without_pedestal(), 320, 240, camera="front") as r:
        q = np.array([0.2, 0.4, 0.8])
        bare = r.render(q)
        arm = _mask(bare, r._render_background())
        assert _mask(r.render(q, q), bare, 12)[arm].mean() < 0.995


def test_ghost_and_arm_pixels_both_present_when_apart():
    with ArmRenderer(Replay(), 320, 240, camera="side") as r:
        q = np.array([0.0, 0.35, 0.9])
        frame = r.render(q, q + np.array([0.0, -0.4, 0.5])).astype(int)
    payload = np.array([0.75, 0.15, 0.15]) * 255
    ghost = np.array(GHOST_RGBA[:3]) * 255
    red = (frame[..., 0] > 120) & (frame[..., 1] < 70) & (frame[..., 2] < 70)
    assert red.sum() > 30  # the arm's payload, untinted where the ghost is elsewhere
    bluish = (frame[..., 2] > frame[..., 0] + 25) & (frame[..., 1] > frame[..., 0] + 15)
    assert bluish.sum() > 150  # the pale cyan ghost over the floor
    assert payload[0] > ghost[0]


def test_only_the_arms_rectangle_is_rendered_and_it_matches_a_full_render():
    with ArmRenderer(Replay(), 320, 240) as r:
        for q in (np.zeros(3), np.array([0.5, 0.2, 1.2]), np.array([-0.4, 0.6, 0.3])):
            r._update(q, q + 0.1)
            rect = r._arm_rect(q, q + 0.1)
            assert rect is not None
            x0, y0, x1, y1 = rect
            assert (x1 - x0) * (y1 - y0) < 0.8 * 320 * 240
            fast, full = r.render(q, q + 0.1), r._render_full(q, q + 0.1)
            assert np.abs(fast.astype(int) - full).max() <= 6


def test_default_camera_shows_the_cylinder():
    replay = Replay()
    with ArmRenderer(replay, 320, 240) as r:  # the default camera, iso
        q = np.array([0.0, 0.4, 0.9])
        shown = r._render_full(q)
        barrel = replay.model.geom("barrel").id
        replay.model.geom_rgba[barrel, 3] = 0.0
        replay.model.geom_matid[barrel] = -1
        hidden = r._render_full(q)
    assert _mask(shown, hidden).sum() > 100  # the barrel covers pixels of its own in the default view


def test_framing_fits_the_arms_reach():
    run = synthetic_run(duration=3.0)
    replay = Replay()
    view = fit_view(replay, "iso", [run.position, run.reference], 320, 240)
    with ArmRenderer(replay, 320, 240, view=view) as r:
        r._update(run.position[0], None)
        cam = r.scene.camera[0]
        pos = (np.asarray(cam.pos) + np.asarray(r.scene.camera[1].pos)) / 2
        fwd, up = np.asarray(cam.forward, float), np.asarray(cam.up, float)
        pts = render.swept_points(replay, [run.position, run.reference], most=400) - pos
        pix = (cam.frustum_top - cam.frustum_bottom) / 240
        x = (pts @ np.cross(fwd, up)) / (pts @ fwd) * cam.frustum_near / pix + 160
        y = (pts @ up) / (pts @ fwd) * cam.frustum_near / pix + 120
        # every corner of every geom at every pose is in the frame, and the swept arm fills it in one direction
        assert x.min() > 0 and x.max() < 320 and y.min() > 0 and y.max() < 240
        assert max(np.ptp(x) / 320, np.ptp(y) / 240) > 0.85
        # and what is drawn matches: the moving arm's pixels stay off the frame's edges
        background = r._render_background()
        for q in run.position[::30]:
            m = np.abs(r._render_full(q).astype(int) - background).sum(axis=2) > 30
            assert m.sum() > 100 and not (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())


def test_shadows_change_the_picture():
    q = np.array([0.0, 0.4, 0.9])
    with ArmRenderer(Replay(), 160, 120, shadows=False) as r:
        plain = r.render(q)
    with ArmRenderer(Replay(), 160, 120, shadows=True) as r:
        shaded = r.render(q)
    assert _mask(plain, shaded, 20).sum() > 50


def test_the_background_follows_a_moved_camera():
    with ArmRenderer(Replay(), 160, 120, camera="free") as r:
        q = np.array([0.1, 0.5, 0.7])
        r.render(q)
        r.camera.azimuth += 40.0
        np.testing.assert_allclose(r.render(q).astype(int), r._render_full(q).astype(int), atol=8)


def test_the_replay_draws_the_configured_arm_where_the_plant_simulates_it():
    """The replay behind the video and the recording kept the MJCF's link lengths, so a configured arm (l2 0.6 m)
    was drawn 0.1 m off the path it was simulated on (a user's try)."""
    import mujoco

    from hydromj import Plant, PlantConfig

    cfg = PlantConfig().replace(**{"arm.l2": 0.6, "arm.l3": 0.25, "arm.d1": 0.33})
    plant = Plant(cfg)
    plant.reset(q0=(0.2, 0.5, 0.8))
    mujoco.mj_forward(plant.model, plant.data)
    drawn = Replay(cfg).pose([0.2, 0.5, 0.8])
    for name in ("tool", "rod_end", "rod_anchor"):
        site = plant.model.site(name).id
        assert np.allclose(drawn.site_xpos[site], plant.data.site_xpos[site], atol=1e-9), name
    stock = Replay(PlantConfig()).pose([0.2, 0.5, 0.8])
    assert not np.allclose(stock.site_xpos[plant.model.site("tool").id], drawn.site_xpos[plant.model.site("tool").id])
