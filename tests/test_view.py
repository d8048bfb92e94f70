"""symmrl.view: the recorded twin is the mirror image, the .rrd file is valid Rerun data.

`view.record` jits a scan of the batched env (with auto-reset), a program of its own:
~55 s to compile on 2 CPU cores, so its test is `slow`. The default tests draw and write
a recording of the session's compiled pure env (tests/conftest.py) and its mirror twin,
stepped with mirrored actions as `view.record` steps them.
"""

import subprocess
import sys
import types

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import symmrl.envs as E
from symmrl import view, view_rrd, view_scene, view_video
from symmrl.envs import stand_turn as st

# shares the session's compiled stand_turn step (conftest `pure_step`) on one xdist worker
pytestmark = pytest.mark.xdist_group("stand_turn_pure")


@pytest.fixture(scope="module")
def recorded():
    return view.record(view.ViewCLI(task="stand_turn", steps=6, actions="random", seed=3))


@pytest.fixture(scope="module")
def pure_recorded(pure, pure_reset, pure_step):
    """``(pure env, Recording)``: 6 steps of 0.5·N(0, 1) actions from a reset, and the
    mirror image of that reset stepped with the mirrored actions (the twin), with the
    heading arrows."""
    sym = pure.symmetry
    s = pure_reset(jax.random.PRNGKey(3))
    m = jax.jit(pure.mirror_state)(s)
    qpos, reward, done, err, arrows = [], [], [], [], []
    for a in 0.5 * jax.random.normal(jax.random.PRNGKey(4), (6, pure.action_size)):
        s, m = pure_step(s, a), pure_step(m, sym.action(a))
        qpos.append(np.stack([s.data.qpos, m.data.qpos]))
        arrows.append(np.stack([pure.command_arrows(x.info)["heading"] for x in (s, m)]))
        reward.append([float(s.reward), float(m.reward)])
        done.append([float(jnp.maximum(s.terminated, s.truncated)),
                     float(jnp.maximum(m.terminated, m.truncated))])
        err.append(float(jnp.max(jnp.abs(m.obs - sym.obs(s.obs)))))
    rec = view.Recording(np.asarray(qpos), np.asarray(reward), np.asarray(done),
                         np.asarray(err), float(pure.dt), arrows={"heading": np.asarray(arrows)})
    return pure, rec


def _check_twin_is_the_mirror_image(pure, rec):
    assert rec.qpos.shape == (6, 2, pure.mj_model.nq)
    n = rec.first_episode()
    assert n >= 2, "episode ended before the check could run"
    assert float(np.max(rec.mirror_error[:n])) < 1e-4  # float32 rounding, see test_stand_turn
    flip = np.array([1.0, -1.0, 1.0])
    for t in range(n):
        pos, _ = view.geom_poses(pure.mj_model, rec.qpos[t, 0])
        tpos, _ = view.geom_poses(pure.mj_model, rec.qpos[t, 1])
        # every drawn geom of the env has a twin geom at its reflected position
        d = np.linalg.norm(pos[:, None, :] - (tpos * flip)[None, :, :], axis=-1)
        assert float(np.max(np.min(d, axis=1))) < 1e-4
    moved = np.abs(rec.qpos[n - 1, 0] - rec.qpos[0, 0]).max()
    assert moved > 1e-3, "the rollout did not move; the check would be vacuous"


@pytest.mark.slow  # ~55 s on 2 cores; test_pure_twin_is_the_mirror_image checks the same
def test_twin_is_the_mirror_image(recorded):  # geometry on the session's compiled env
    _check_twin_is_the_mirror_image(*recorded)


def test_pure_twin_is_the_mirror_image(pure_recorded):
    _check_twin_is_the_mirror_image(*pure_recorded)


def test_rrd_file_is_valid(pure_recorded, tmp_path):
    pure, rec = pure_recorded
    path = tmp_path / "r.rrd"
    view.write_rrd(pure.mj_model, rec, str(path), progress=False)
    ok = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(path)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", str(path)],
                         capture_output=True, text=True, timeout=120).stdout
    for entity in ("world/env/capsules", "world/twin/capsules", "world/env/planes",
                   "world/twin/arrows", "mirror_error", "reward/env"):
        assert entity in out, entity


def test_view_rejects_a_task_without_a_model(capsys):
    assert view.main(["--task", "probe", "--steps", "2"]) == 2
    assert "no MuJoCo model" in capsys.readouterr().err


def test_view_rejects_bad_settings():
    with pytest.raises(ValueError, match="steps must be >= 1"):
        view.ViewCLI(steps=0)
    with pytest.raises(ValueError, match="--twin-policy needs --run"):
        view.ViewCLI(twin_policy=True)
    with pytest.raises(ValueError, match="--video-size must be two even numbers >= 16"):
        view.ViewCLI(video_size=(641, 360))
    with pytest.raises(ValueError, match="--mp4 must name a .mp4 file"):
        view.ViewCLI(mp4="x.avi")
    with pytest.raises(ValueError, match="nothing to write"):
        view.ViewCLI(out="")


# ---------------------------------------------------------------- what is drawn
@pytest.fixture(scope="module")
def dribble_twin():
    """``(pure dribble env, Recording)``: a reset and its mirror image (`mirror_state`),
    each stepped 5 times by C MuJoCo with zero controls (no MJX step to compile), with
    the command arrows of both infos."""
    env = E.make("dribble", randomize=False)
    s = jax.jit(env.reset)(jax.random.PRNGKey(2))
    m = env.mirror_state(s)
    mj, frames = env.mj_model, []
    datas = [mujoco.MjData(mj) for _ in range(2)]
    for d, x in zip(datas, (s, m)):
        d.qpos[:], d.qvel[:] = np.asarray(x.data.qpos), np.asarray(x.data.qvel)
    for _ in range(5):
        for d in datas:
            mujoco.mj_step(mj, d, nstep=4)
        frames.append(np.stack([d.qpos.copy() for d in datas]))
    arrows = {k: np.stack([np.asarray(v), np.asarray(env.command_arrows(m.info)[k])])
              for k, v in env.command_arrows(s.info).items()}
    T = len(frames)
    rec = view.Recording(np.asarray(frames), np.zeros((T, 2)), np.zeros((T, 2)), np.zeros(T),
                         float(env.dt), arrows={k: np.repeat(v[None], T, 0)
                                                for k, v in arrows.items()})
    return env, rec, s


def _rendered_geoms(model):
    """The geom ids MuJoCo's visualiser puts in its scene with the viewer's options."""
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    scn = mujoco.MjvScene(model, 2000)
    mujoco.mjv_updateScene(model, data, view_scene.SCENE_OPTION, None, mujoco.MjvCamera(),
                           mujoco.mjtCatBit.mjCAT_ALL, scn)
    return {g.objid for g in scn.geoms[:scn.ngeom] if g.objtype == mujoco.mjtObj.mjOBJ_GEOM}


def test_the_rrd_draws_every_geom_mujoco_renders(pure, dribble_twin):
    models = {"stand_turn": pure.mj_model, "dribble": dribble_twin[0].mj_model,
              "door": E.make("door", randomize=False).mj_model,
              "slope": E.make("slope", randomize=False).mj_model}
    for task, model in models.items():
        groups = view_scene.drawable(model)
        drawn = set(np.concatenate(list(groups.values())).tolist())
        assert drawn == _rendered_geoms(model), task
        assert not view_scene.undrawn(model), task
        planes = {model.geom(i).name for i in groups["planes"]}
        assert planes == ({"floor", "incline"} if task == "slope" else {"floor"}), task
    door = models["door"]
    assert door.geom("door_panel").id in view_scene.drawable(door)["boxes"]
    ball = models["dribble"].geom("ball").id
    assert ball in view_scene.drawable(models["dribble"])["spheres"]


def test_meshes_are_reported_as_not_drawn():
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><asset><mesh name="m" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/></asset>'
        '<worldbody><geom type="mesh" mesh="m"/><geom size="0.1"/></worldbody></mujoco>')
    assert view_scene.undrawn(model) == {"mesh": 1}
    assert set(view_scene.drawable(model)) == {"spheres"}


def test_slope_incline_is_drawn_where_the_env_puts_it():
    """The per-env incline (`Slope.model`) goes through `view.scene_of` into the
    Recording and is drawn as a box whose top face is the incline plane, in the
    material's colour; a flat tile's incline is 1 m below the floor."""
    from symmrl.envs import slope_terrain as terrain

    env = E.make("slope", randomize=False)
    mj, inc = env.mj_model, env.mj_model.geom("incline").id
    poses = []
    for level in (5, 0):
        info = {"terrain": {"level": jnp.int32(level), "column": jnp.int32(0)},
                "cmd": {"heading": jnp.float32(0.5)}}
        (gpos, gquat), arrows = view.scene_of(env, info)
        np.testing.assert_allclose(arrows["heading"], st.HEADING_ARROW * np.array(
            [np.cos(0.5), np.sin(0.5), 0.0]), rtol=1e-6)
        poses.append((np.asarray(gpos), np.asarray(gquat)))
    q = mj.key_qpos[0]
    rec = view.Recording(np.stack([q, q])[None], np.zeros((1, 2)), np.zeros((1, 2)),
                         np.zeros(1), 0.02, geom_pos=np.stack([p for p, _ in poses])[None],
                         geom_quat=np.stack([r for _, r in poses])[None])
    pose = view_scene.Poser(mj, rec)
    tops = []
    for e, level in enumerate((5, 0)):
        d = pose(0, e)
        mats = d.geom_xmat.reshape(-1, 3, 3)
        half, centre = view_rrd.plane_boxes(mj.geom_size[[inc]], d.geom_xpos[[inc]],
                                            mats[[inc]], reach=4.0)
        normal = mats[inc, :, 2]
        tops.append(centre[0] + normal * half[0, 2])
        theta = np.arctan(terrain.slope(level, 0))
        np.testing.assert_allclose(normal, [-np.sin(theta), 0, np.cos(theta)], atol=1e-6)
        np.testing.assert_allclose(half[0], [4.0, 4.0, view_rrd.PLANE_THICKNESS / 2])
    np.testing.assert_allclose(tops[0], [2.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(tops[1], [2.0, 0.0, -1.0], atol=1e-6)  # below the floor
    np.testing.assert_array_equal(mj.geom_pos[inc], [2.0, 0.0, 0.0])  # the model is unchanged
    np.testing.assert_allclose(view_scene.geom_colors(mj)[inc], [0.45, 0.35, 0.25, 1.0])
    floor = view_scene.geom_colors(mj)[mj.geom("floor").id]  # the checker's mean colour
    assert floor[2] > floor[0] and 0.1 < floor[:3].mean() < 0.4


def test_twin_offset_axis():
    flat, sloped = types.SimpleNamespace(), types.SimpleNamespace(flat_terrain=False)
    args = view.ViewCLI(twin_offset=2.0)
    np.testing.assert_array_equal(view.twin_shift(flat, args), [2.0, 0, 0])
    np.testing.assert_array_equal(view.twin_shift(sloped, args), [0, 2.0, 0])
    np.testing.assert_array_equal(
        view.twin_shift(sloped, view.ViewCLI(twin_offset=2.0, twin_axis="x")), [2.0, 0, 0])


# ---------------------------------------------------------------- dribble: ball, arrows, paths
def test_dribble_ball_arrow_and_paths_are_mirrored(dribble_twin, tmp_path):
    env, rec, s = dribble_twin
    mj, ball = env.mj_model, env.mj_model.geom("ball").id
    flip = np.array([1.0, -1.0, 1.0])
    for t in range(len(rec.qpos)):  # the twin's ball is drawn at the env's, reflected
        pos, _ = view.geom_poses(mj, rec.qpos[t, 0])
        tpos, _ = view.geom_poses(mj, rec.qpos[t, 1])
        np.testing.assert_allclose(tpos[ball], pos[ball] * flip, atol=1e-5)
    moved = np.abs(rec.qpos[-1, 0, env.ball_qpos:] - rec.qpos[0, 0, env.ball_qpos:]).max()
    assert moved > 1e-3, "the ball did not move; the check would be vacuous"
    v = rec.arrows["ball velocity"][0]  # the command arrow: world-frame (vx, vy, 0)
    cmd = s.info["cmd"]
    np.testing.assert_allclose(v[0], [float(cmd["vx"]), float(cmd["vy"]), 0.0])
    np.testing.assert_allclose(v[1], v[0] * flip, atol=1e-7)
    assert abs(v[0, 1]) > 1e-3
    xy = view.paths(env, rec)  # the top view: the twin mirrored back overlays the env
    assert set(xy) == {"base", "ball"}
    for name, p in xy.items():
        np.testing.assert_allclose(p[:, 1] * [1, -1], p[:, 0], atol=1e-5, err_msg=name)
    np.testing.assert_allclose(xy["ball"][:, 0], rec.qpos[:, 0, env.ball_qpos:env.ball_qpos + 2])
    png = tmp_path / "d.png"
    view.write_plot(env, rec, str(png))
    assert png.stat().st_size > 10_000


def test_dribble_rrd_has_ball_planes_and_arrows(dribble_twin, tmp_path):
    env, rec, _ = dribble_twin
    path = tmp_path / "d.rrd"
    view.write_rrd(env.mj_model, rec, str(path), progress=False)
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", str(path)],
                         capture_output=True, text=True, timeout=120).stdout
    for who in ("env", "twin"):
        for entity in ("spheres", "planes", "arrows", "capsules", "boxes"):
            assert f"/world/{who}/{entity} " in out, (who, entity)
    assert "Arrows3D:vectors" in out


def test_arrow_archetype_carries_the_vectors():
    arch = view_rrd.arrow_archetype(np.array([1.0, 2.0, 3.0]),
                                    {"a": np.array([0.5, -0.5, 0.0]), "b": np.ones(3)})
    np.testing.assert_allclose(arch.vectors.as_arrow_array().to_pylist(),
                               [[0.5, -0.5, 0.0], [1, 1, 1]])
    np.testing.assert_allclose(arch.origins.as_arrow_array().to_pylist(), [[1, 2, 3]] * 2)


def test_stand_turn_heading_arrow_is_mirrored(pure_recorded):
    pure, rec = pure_recorded
    v = rec.arrows["heading"]
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), st.HEADING_ARROW, rtol=1e-6)
    np.testing.assert_allclose(v[:, 1], v[:, 0] * [1, -1, 1], atol=1e-7)
    assert np.abs(v[:, 0, 1]).max() > 1e-3


# ---------------------------------------------------------------- video
@pytest.fixture(scope="module")
def gl():
    return view_video.gl_backend()


def _iou(a, b):
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_video_twin_panel_is_the_env_panel_flipped(pure_recorded, gl):
    """Segmentation images: the twin's robot covers the env's pixels mirrored left to
    right (the mirror camera), and not the unmirrored ones."""
    pure, rec = pure_recorded
    body = pure.mj_model.geom_bodyid
    w, h = 96, 64
    n = 0
    for seg in view_video.render_frames(pure.mj_model, rec, w, h, shadows=False,
                                        segmentation=True):
        assert seg.shape == (h, 2 * w)
        robot = (seg >= 0) & (body[np.maximum(seg, 0)] != 0)
        env, twin = robot[:, :w], robot[:, w:]
        assert env.sum() > 100
        assert _iou(twin, env[:, ::-1]) > 0.97
        assert _iou(twin, env) < 0.8
        n += 1
    assert n == len(rec.qpos)


@pytest.mark.filterwarnings("ignore:os.fork")  # JAX's warning on ffmpeg's fork + exec
def test_mp4_is_written_and_decodes(pure_recorded, gl, tmp_path):
    import imageio_ffmpeg

    pure, rec = pure_recorded
    path = tmp_path / "v.mp4"
    frames = list(view_video.render_frames(pure.mj_model, rec, 64, 48, shadows=False))
    assert view_video.write_mp4(str(path), frames, fps=1 / rec.dt) == len(rec.qpos)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert meta["size"] == (128, 48) and meta["fps"] == pytest.approx(1 / rec.dt)
    decoded = [np.frombuffer(f, np.uint8).reshape(48, 128, 3) for f in reader]
    assert len(decoded) == len(rec.qpos)
    err = np.abs(decoded[-1].astype(float) - frames[-1]).mean()
    assert err < 12 and frames[-1].std() > 10  # H.264 is lossy; the frame is not blank


def test_mp4_without_a_gl_backend_says_what_was_tried(monkeypatch, capsys, tmp_path):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(view_video, "BACKENDS", ("egl", "osmesa"))
    monkeypatch.setattr(view_video, "_probe", lambda b: f"no {b} here")
    code = view.main(["--task", "stand_turn", "--mp4", str(tmp_path / "v.mp4"), "--out", ""])
    err = capsys.readouterr().err
    assert code == 1
    for said in ("MUJOCO_GL=egl: no egl here", "MUJOCO_GL=osmesa: no osmesa here",
                 "libegl1", "libosmesa6"):
        assert said in err, said
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.slow  # ~35 s on 2 cores: compiles the batched dribble step (`view.record`)
@pytest.mark.filterwarnings("ignore:os.fork")
def test_view_cli_dribble_writes_rrd_mp4_and_plot(tmp_path, capsys):
    import imageio_ffmpeg

    rrd, mp4, png = tmp_path / "d.rrd", tmp_path / "d.mp4", tmp_path / "d.png"
    assert view.main(["--task", "dribble", "--steps", "12", "--out", str(rrd), "--mp4",
                      str(mp4), "--video-size", "64", "48", "--no-shadows", "--plot",
                      str(png)]) == 0
    assert "wrote" in capsys.readouterr().out
    reader = imageio_ffmpeg.read_frames(str(mp4))
    assert next(reader)["size"] == (128, 48) and len(list(reader)) == 12
    assert rrd.stat().st_size > 0 and png.stat().st_size > 10_000
    pure, rec = view.record(view.ViewCLI(task="dribble", steps=12))  # the compiled program
    n = rec.first_episode()
    v = rec.arrows["ball velocity"][:n]
    np.testing.assert_allclose(v[:, 1], v[:, 0] * [1, -1, 1], atol=1e-6)
    assert rec.geom_pos.shape == (12, 2, pure.mj_model.ngeom, 3)
    xy = view.paths(pure, rec)["ball"][:n]
    np.testing.assert_allclose(xy[:, 1] * [1, -1], xy[:, 0], atol=1e-4)


def test_mp4_without_the_video_extra_names_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    assert view.main(["--task", "stand_turn", "--mp4", str(tmp_path / "v.mp4")]) == 1
    assert capsys.readouterr().err == ("error: imageio-ffmpeg is not installed; pip install "
                                       "'symmrl[video]'\n")
