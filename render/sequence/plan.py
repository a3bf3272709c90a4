"""From a sequence config to a dataset plan whose frames are instants of one trajectory.

A sequence is a dataset (:mod:`render.dataset`: the same folder, manifest,
resume and workers) whose frame ``k`` is the instant ``t_k = k / fps``, the
middle of its exposure window ``[t_k - D/2, t_k + D/2]`` with
``D = (H - 1) line_time + exposure`` (:func:`render.engine.slices.frame_duration_s`).

* The camera follows its keyframes (:class:`~render.sequence.trajectory.Trajectory`).
  The camera plugin moves a camera at constant linear and angular velocity
  within a frame, so frame ``k`` gets the trajectory's tangent at ``t_k``:
  its velocity and angular velocity there, and the pose at the window's start
  that this motion carries onto the trajectory's own pose at ``t_k``. Within
  one exposure the camera's motion is that tangent; at ``t_k``, where the
  ground truth is labelled, it is exact.
* Objects with keyframes (and objects with a ``velocity_mps`` or an
  ``angular_velocity_dps``, which move and spin on through the whole
  sequence) are posed exactly from their trajectory in
  every time slice of the frame (:meth:`render.engine.core.Engine.set_object_poses`),
  rotation included. Each frame's scene description holds them at their pose
  at ``t_k``.

A frame's JSON records the camera's ``R``, ``t`` at ``t_k`` (where ``Z``,
normals and ids are) and ``"sequence": {"frame", "frames", "fps", "time_s",
"exposure_window_s"}``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np

from ..config import LoadedConfig, validate_frame
from ..dataset.plan import DatasetPlan, fingerprint, report_frames, validate_with_table
from ..dataset.spec import DatasetCfg
from ..engine.kernel import KernelSpec, needs_time
from ..engine.slices import frame_duration_s
from ..errors import ConfigError, KeyedError
from ..events.config import EventsCfg
from ..scene.assets import scene_problems
from ..validation import key_part, read_toml, set_dotted
from .config import SequenceCfg, check_object_turns, object_rotations
from .emission import EmissionTrack
from .trajectory import Pose, Trajectory, euler_xyz_deg, rotate_about_world

#: the [camera] keys a sequence's camera keyframes replace
POSE_KEYS = ("position", "look_at", "up", "R", "t")
#: models whose flow this package can give: the equirectangular image wraps around at its seam
FLOW_MODELS = ("pinhole", "thin_lens", "orthographic", "fisheye", "lens")


@dataclass(frozen=True)
class MovingObject:
    """An object that moves through the sequence.

    Attributes
    ----------
    iid : int
        Instance id (1-based).
    name : str
    trajectory : Trajectory
    scale : tuple of float
        The object's ``scale`` per axis (constant).
    had_velocity : bool
        It moves by its ``velocity_mps`` and ``angular_velocity_dps`` (a straight
        line and a constant spin through the whole sequence).
    """

    iid: int
    name: str
    trajectory: Trajectory
    scale: tuple
    had_velocity: bool = False


@dataclass(frozen=True)
class SequencePlan(DatasetPlan):
    """A :class:`~render.dataset.plan.DatasetPlan` whose frames are instants of a trajectory.

    Attributes
    ----------
    sequence : SequenceCfg
        The validated ``[sequence]`` table.
    camera_track : Trajectory or None
        The camera's centre and camera -> world rotation; ``None``: the
        ``[camera]`` pose throughout.
    static_pose : (R, t)
        The ``[camera]`` pose (world -> camera), used without camera keyframes.
    objects : tuple of MovingObject
    window_s : float
        ``D``, the length of each frame's exposure window (seconds).
    flow : bool
        ``outputs.flow``: optical flow to the neighbouring frames.
    emissions : tuple of EmissionTrack
        Keyframed area-emitter radiance and light intensity (a frame holds
        its value at ``t_k`` through its exposure).
    events : EventsCfg or None
        The ``[events]`` table: an event camera on the sequence.
    placed : tuple of render.sequence.placed.PlacedObject
        A ``[placement]``'s objects (placed once; with physics each also in
        ``objects``, moving along its recorded fall), after the scene file's
        objects: labelled ones, then distractors.
    placement_report : dict or None
        The placement's report: every frame's JSON ``placement`` block.
    """

    sequence: SequenceCfg
    camera_track: Optional[Trajectory]
    static_pose: tuple
    objects: tuple
    window_s: float
    flow: bool
    emissions: tuple = ()
    events: Optional[EventsCfg] = None
    placed: tuple = ()
    placement_report: Optional[dict] = None

    def time_s(self, index: int) -> float:
        """``t_k = k / fps`` (seconds)."""
        return self.sequence.time_s(index)

    def camera_pose(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """World -> camera ``(R, t)`` of the trajectory at ``time_s``."""
        if self.camera_track is None:
            return tuple(np.array(a, float) for a in self.static_pose)
        R = self.camera_track.rotation(time_s).T
        return R, -R @ self.camera_track.position(time_s)

    def object_matrices(self, time_s: float) -> dict[int, np.ndarray]:
        """Instance id -> 4x4 local -> world matrix of every moving object at ``time_s``."""
        return {m.iid: m.trajectory.matrix(time_s, m.scale) for m in self.objects}

    def emission(self, time_s: float) -> tuple[dict, dict]:
        """``(radiance by instance id, intensity by light index)`` of the keyframed emitters at ``time_s``."""
        radiance = {e.index: e.value(time_s) for e in self.emissions if e.kind == "object"}
        return radiance, {e.index: e.value(time_s) for e in self.emissions if e.kind == "light"}

    def poses(self, index: int) -> dict[int, Pose]:
        """The pose functions of frame ``index``'s time slices (time since the start of its window)."""
        start = self.time_s(index) - self.window_s / 2.0
        return {m.iid: Pose(m.trajectory, m.scale, start) for m in self.objects}

    def frame_raw(self, index: int) -> dict:
        """Frame ``index``'s config: the camera at its window's start moving along the tangent, objects at ``t_k``."""
        t, half = self.time_s(index), self.window_s / 2.0
        raw = copy.deepcopy(self.raw)
        if self.camera_track is not None:
            track = self.camera_track
            v, w = track.velocity(t), track.angular_velocity(t)
            centre = track.position(t) - v * half
            R = rotate_about_world(-w * half, track.rotation(t)).T  # world -> camera at the window's start
            raw.setdefault("camera", {}).update(R=R.tolist(), t=(-R @ centre).tolist(),
                                 motion={"linear_velocity_mps": v.tolist(), "angular_velocity_dps": np.degrees(w).tolist()})
        overrides = raw.setdefault("scene", {}).setdefault("objects", {})
        placed = {p.name for p in self.placed}
        for m in self.objects:
            if m.name in placed:  # not the scene file's: frame() adds it
                continue
            entry = overrides.setdefault(m.name, {})
            entry["position"] = m.trajectory.position(t).tolist()
            entry["rotation_deg"] = euler_xyz_deg(m.trajectory.rotation(t)).tolist()
            if m.had_velocity:  # its motion is the trajectory's: the frame's description holds it at t_k
                entry["velocity_mps"] = [0.0, 0.0, 0.0]
                entry["angular_velocity_dps"] = [0.0, 0.0, 0.0]
        return raw

    def values(self, index: int) -> dict:
        """A sequence samples nothing: its frames are set by time (:meth:`frame_raw`)."""
        return {}

    def frame(self, index: int) -> tuple[dict, LoadedConfig]:
        loaded = validate_frame(self.path, self.frame_raw(index))
        loaded.sequence = self
        if self.placed:  # the placed objects after the scene file's, at their pose at t_k
            loaded = loaded.with_scene(loaded.scene.model_copy(update={"objects": [*loaded.scene.objects, *self.placed_objects(index)]}))
        return {}, loaded

    def placed_objects(self, index: int) -> list:
        """The ``[placement]``'s objects (``Object``) at frame ``index``'s instant ``t_k``."""
        from ..scene.description import Object

        t, out = self.time_s(index), []
        for p in self.placed:
            table = dict(p.table)
            if p.trajectory is not None:
                table.update(position=p.trajectory.position(t).tolist(), rotation_deg=euler_xyz_deg(p.trajectory.rotation(t)).tolist())
            out.append(Object.model_validate(table))
        return out

    # ------------------------------------------------------------ the dataset worker's hooks
    def metadata(self, index: int, values: dict) -> dict:
        t, half = self.time_s(index), self.window_s / 2.0
        out = {"sequence": {"name": self.name, "frame": index, "frames": self.count, "fps": self.sequence.fps,
                            "time_s": t, "exposure_window_s": [t - half, t + half]}}
        if self.placement_report is not None:
            out["placement"] = self.placement_report
        return out

    def render(self, pipeline, loaded: LoadedConfig, index: int, camera_index: int, extra: dict):
        """Frame ``index``: objects on their trajectories in every slice, the camera's pose at ``t_k`` in the JSON, flow."""
        engine = pipeline.engine
        engine.set_object_poses(self.poses(index))
        distractors = [p.name for p in self.placed if not p.label]
        if distractors:  # loaded (and moving) after the labelled objects; background (id 0) in every label
            labelled = [o for o in loaded.scene.objects if o.name not in distractors]
            engine.set_instances({i: i for i in range(1, len(labelled) + 1)}, [o.name for o in labelled])
            loaded = loaded.with_scene(loaded.scene.model_copy(update={"objects": labelled}))
        if self.emissions:
            engine.set_emission(*self.emission(self.time_s(index)))
        frame = pipeline.frame(loaded, index, extra_metadata=extra, camera_index=camera_index)
        R, t = self.camera_pose(self.time_s(index))
        frame.metadata["camera"].update(R=R.tolist(), t=t.tolist())
        if frame.metadata.get("objects") is not None:  # object poses in the camera at t_k, as the JSON's camera is
            from ..labels.objects import objects_block, xml_objects_block

            cam = replace(loaded.camera, R=R, t=t)
            frame.metadata["objects"] = (xml_objects_block(loaded.xml.objects, cam, frame.ground_truth["id"]) if loaded.scene is None
                                         else objects_block(loaded.scene, cam, frame.ground_truth["id"], frame.ground_truth["amodal"]))
        if self.flow:
            from .flow import sequence_flow

            frame.ground_truth.update(sequence_flow(self, engine, loaded, index, frame.ground_truth))
        return frame

    def write_extra(self, frame, root: Path, stem: str) -> dict:
        """``flow/<stem>.png`` (KITTI) and ``flow/<stem>.flo`` (Middlebury): the forward flow."""
        if not self.flow:
            return {}
        from .formats import write_flo, write_kitti_png

        files = {"flow_kitti": Path(root) / "flow" / f"{stem}.png", "flow_flo": Path(root) / "flow" / f"{stem}.flo"}
        write_kitti_png(files["flow_kitti"], frame.ground_truth["flow_fw"])
        write_flo(files["flow_flo"], frame.ground_truth["flow_fw"])
        return files


# ------------------------------------------------------------ planning
def _object_tracks(path, seq: SequenceCfg, loaded: LoadedConfig, t_end: float) -> tuple[list, list[str]]:
    """The moving objects of a sequence and the problem lines of its object keyframes."""
    lines, out = [], []
    scene = loaded.scene
    if seq.objects and scene is None:
        return [], [f"{path}: sequence.objects: keyframed objects need a scene in our TOML format (not Mitsuba XML)"]
    for name, keys in seq.objects.items():
        key = f"sequence.objects.{key_part(name)}"
        try:
            obj = scene.object(name)
        except KeyError:
            lines.append(f"{path}: {key}: no object named {name!r} in {scene.path}")
            continue
        if obj.moves:
            what = "a velocity_mps" if any(obj.velocity_mps) else "an angular_velocity_dps"
            lines.append(f"{path}: {key}: the object has {what}: give its motion either as velocities or as keyframes")
            continue
        try:
            check_object_turns(keys, obj.rotation_deg, key)
        except KeyedError as e:
            lines.append(f"{path}: {e.key}: {e.message}")
            continue
        positions = [k.position if k.position is not None else obj.position for k in keys]
        track = Trajectory.of([k.time_s for k in keys], positions, object_rotations(keys, obj.rotation_deg), seq.interpolation)
        if track.moves:
            out.append(MovingObject(scene.instance_id(name), name, track, tuple(obj.scale_vector())))
    if scene is not None:
        for iid, obj in enumerate(scene.objects, start=1):
            if obj.moves and obj.name not in seq.objects:  # a straight line and a steady spin through the whole sequence
                times = steady_motion_times(obj, -1.0, t_end + 1.0)
                track = Trajectory.of(times, [obj.to_world(s)[:3, 3] for s in times], [obj.rotation_at(s) for s in times], "linear")
                out.append(MovingObject(iid, obj.name, track, tuple(obj.scale_vector()), had_velocity=True))
    return sorted(out, key=lambda m: m.iid), lines


def _placed_tracks(path: Path, table: dict, loaded: LoadedConfig) -> tuple[list, dict, list]:
    """A ``[placement]`` placed once (:func:`render.sequence.placed.place_once`): its objects, report and moving objects.

    ``path`` is the file the table is written in (the config or its scene
    file): its relative assets resolve against its folder, error lines name it.
    """
    from .placed import place_once

    placed, report = place_once(path, table, loaded.scene, loaded.cfg.seed)
    first = len(loaded.scene.objects) + 1
    tracks = [MovingObject(iid, p.name, p.trajectory, p.scale) for iid, p in enumerate(placed, start=first) if p.trajectory is not None]
    return placed, report, tracks


def _emission_tracks(path, seq: SequenceCfg, loaded: LoadedConfig) -> tuple[list, list[str]]:
    """The keyframed emitters (object radiance, light intensity) and the problem lines of their keyframes."""
    scene, out, lines = loaded.scene, [], []
    with_radiance = {n: keys for n, keys in seq.objects.items() if any(k.radiance is not None for k in keys)}
    if (with_radiance or seq.lights) and scene is None:
        return [], [f"{path}: sequence: radiance and intensity keyframes need a scene in our TOML format (not Mitsuba XML)"]
    for name, keys in with_radiance.items():
        key = f"sequence.objects.{key_part(name)}"
        try:
            obj = scene.object(name)
        except KeyError:
            continue  # named by _object_tracks
        if obj.emitter is None:
            i = next(i for i, k in enumerate(keys) if k.radiance is not None)
            lines.append(f"{path}: {key}[{i}].radiance: the object has no emitter (give it one in the scene to keyframe its radiance)")
            continue
        values = [k.radiance if k.radiance is not None else obj.emitter.radiance for k in keys]
        if seq.radiance_interpolation == "log" and min(min(v) for v in values) <= 0:
            lines.append(f"{path}: {key}: radiance_interpolation = 'log' needs every channel above 0 (the scene's radiance "
                         f"{obj.emitter.radiance} fills the keyframes that give none)")
            continue
        out.append(EmissionTrack("object", scene.instance_id(name), np.array([k.time_s for k in keys]), np.array(values, float),
                                 seq.radiance_interpolation))
    for name, keys in seq.lights.items():
        key, index = f"sequence.lights.{name}", int(name)
        if index >= len(scene.lights):
            lines.append(f"{path}: {key}: the scene has {len(scene.lights)} lights (indices 0 to {len(scene.lights) - 1})")
            continue
        if scene.lights[index].type not in ("point", "spot"):
            lines.append(f"{path}: {key}: intensity keyframes are for point and spot lights (light {index} is {scene.lights[index].type})")
            continue
        out.append(EmissionTrack("light", index, np.array([k.time_s for k in keys]), np.array([k.intensity for k in keys], float),
                                 seq.radiance_interpolation))
    return out, lines


def steady_motion_times(obj, t0_s: float, t1_s: float) -> np.ndarray:
    """Keyframe times over ``[t0_s, t1_s]`` that carry an object's constant velocity and spin exactly.

    Positions between keyframes are linear, which a constant velocity is.
    Slerp between ``exp(t_i [w]x) R0`` and ``exp(t_i+1 [w]x) R0`` turns about
    ``w`` at the constant rate ``|w|``, which the spin is, as long as the two are
    less than half a turn apart: the keyframes are at most a quarter turn apart.
    """
    turn = float(np.linalg.norm(np.radians(obj.angular_velocity_dps))) * (t1_s - t0_s)
    return np.linspace(t0_s, t1_s, max(2, int(np.ceil(turn / (np.pi / 2))) + 1))


def _camera_track(seq: SequenceCfg) -> Optional[Trajectory]:
    if not seq.camera:
        return None
    poses = [k.pose(f"sequence.camera[{i}]") for i, k in enumerate(seq.camera)]
    return Trajectory.of([k.time_s for k in seq.camera], [c for c, _ in poses], [r for _, r in poses], seq.interpolation)


def sequence_problems(path, seq: SequenceCfg, loaded: LoadedConfig) -> list[str]:
    """Lines for what the ``[sequence]`` table and the frame config cannot do together (the shutter, flow)."""
    cfg, lines = loaded.cfg, []
    if cfg.dataset is not None:
        lines.append(f"{path}: dataset: a config has either [sequence] or [dataset]: a sequence's frames are set by time")
    if cfg.rig is not None:
        lines.append(f"{path}: rig: a sequence has one [camera] (rigs in sequences are not supported)")
    if cfg.camera.motion is not None:
        lines.append(f"{path}: camera.motion: in a sequence the camera moves by [[sequence.camera]] keyframes "
                     "(its velocity within each frame is the trajectory's tangent)")
    if cfg.sensor is not None and cfg.sensor.exposure_s == "auto":
        lines.append(f"{path}: sensor.exposure_s: a sequence needs a fixed exposure in seconds: each frame's exposure "
                     "window is centred on its instant k / fps, so it must be known before rendering (got 'auto')")
        return lines
    window = frame_duration_s(loaded.camera.height, loaded.line_time_s, loaded.exposure_s)
    if window > 1.0 / seq.fps * (1 + 1e-12):
        key = "sensor.rolling_shutter.line_time_us" if loaded.line_time_s > 0 else "sensor.exposure_s"
        lines.append(f"{path}: {key}: each frame's exposure window ((H - 1) line_time + exposure = {window:.6g} s) is longer than "
                     f"the time between frames (1 / fps = {1.0 / seq.fps:.6g} s)")
    if cfg.outputs.flow:
        if loaded.camera.model not in FLOW_MODELS:
            lines.append(f"{path}: outputs.flow: the {loaded.camera.model} model has no flow here: its image wraps around "
                         "at the seam, so a displacement there has two values (models with flow: " + ", ".join(FLOW_MODELS) + ")")
        if loaded.line_time_s > 0:
            lines.append(f"{path}: outputs.flow: needs a global shutter (sensor.rolling_shutter.line_time_us = 0): flow is "
                         "between the frames' instants, and with a rolling shutter every row has its own")
    return lines


def plan_sequence(path: str | Path, raw: Optional[dict] = None, overrides: Optional[dict] = None) -> SequencePlan:
    """Read and validate a sequence config (``[sequence]`` table) into a :class:`SequencePlan`.

    Parameters
    ----------
    path : path-like
        The config file (error lines name it; relative files resolve against it).
    raw : dict, optional
        The parsed TOML (default: read ``path``).
    overrides : dict, optional
        Dotted keys set first (``render image --spp``, ``--seed``).

    Raises
    ------
    ConfigError
        One ``file: key: message`` line per problem, keyframes included
        (``sequence.camera[2].time_s: keyframes must be in time order ...``).
    """
    path = Path(path)
    raw = copy.deepcopy(read_toml(path) if raw is None else raw)
    for key, value in (overrides or {}).items():
        try:
            set_dotted(raw, key, value)
        except KeyedError as e:
            raise ConfigError(f"{path}: {e.key}: {e.message}")
    if not isinstance(raw.get("sequence"), dict):
        raise ConfigError(f"{path}: sequence: required by 'render sequence' (a [sequence] table with fps and frames or duration_s)")
    _, seq = validate_with_table(path, raw, SequenceCfg, "sequence")

    base = copy.deepcopy(raw)
    camera_track = _camera_track(seq)
    if camera_track is not None and isinstance(base.get("camera"), dict):
        for key in POSE_KEYS:  # the keyframes pose the camera; a [camera] pose is for `render check` only
            base["camera"].pop(key, None)
    if camera_track is not None:  # the pose at frame 0 for the checks below (frames set their own)
        R = camera_track.rotation(0.0).T
        probe = copy.deepcopy(base)
        probe.setdefault("camera", {}).update(R=R.tolist(), t=(-R @ camera_track.position(0.0)).tolist())
    else:
        probe = base
    loaded = validate_frame(path, probe)
    lines = sequence_problems(path, seq, loaded)
    count = seq.frame_count
    window = frame_duration_s(loaded.camera.height, loaded.line_time_s, loaded.exposure_s)
    objects, object_lines = _object_tracks(path, seq, loaded, seq.time_s(count - 1) + window)
    lines += object_lines
    emissions, emission_lines = _emission_tracks(path, seq, loaded)
    lines += emission_lines
    events = None
    if raw.get("events") is not None:
        _, events = validate_with_table(path, raw, EventsCfg, "events")
        if loaded.cfg.sensor is None:
            lines.append(f"{path}: events: an event camera sees the photo-electron rate of the sensor stage: add a [sensor] table")
        lines += [f"{path}: events.formats: {m}" for m in events.format_problems(seq.time_s(count - 1))]
    if loaded.scene is not None:
        lines += scene_problems(loaded.scene, loaded.cfg.scene.objects, path)
    if lines:
        raise ConfigError(lines)
    placed, report = (), None
    if loaded.placement_table is not None:  # the config's or its scene file's; after the other checks: the fall is simulated here
        placed, report, tracks = _placed_tracks(*loaded.placement_table, loaded)
        objects = sorted([*objects, *tracks], key=lambda m: m.iid)

    plan = SequencePlan(
        path=path.resolve(), raw=base, dataset=DatasetCfg(frames=count), seed=loaded.cfg.seed, count=count,
        name=loaded.cfg.name or path.stem, kernels=(), cameras=(), varying_objects=(), varying_lights=(),
        fingerprint=fingerprint(raw, Path(loaded.cfg.scene.file)), placement=None, placed_materials=None,
        sequence=seq, camera_track=camera_track, static_pose=(loaded.camera.R.tolist(), loaded.camera.t.tolist()),
        objects=tuple(objects), window_s=window, flow=loaded.cfg.outputs.flow, emissions=tuple(emissions), events=events,
        placed=tuple(placed), placement_report=report)
    first = plan.frame(0)[1]
    moving = tuple(m.iid for m in objects)
    camera_moves = camera_track is not None and camera_track.moves
    spec = KernelSpec.of(first)
    # the kernel every frame runs: time on when the camera moves in any frame (or objects within an exposure)
    spec = replace(spec, moving=moving, timed=camera_moves or needs_time(first.camera, first.exposure_s, first.line_time_s, bool(moving)))
    return replace(plan, kernels=(spec,))


def check_frames(plan: SequencePlan) -> None:
    """Validate the config of every frame of ``plan`` before any renders.

    :func:`plan_sequence` validates the keyframes and frame 0; each later
    frame has its own camera pose and velocity and its own object poses,
    validated here as the worker will validate them (a few milliseconds a
    frame), so that ``render sequence`` and ``render check`` refuse a bad
    frame before anything is written, naming it.

    Raises
    ------
    ConfigError
        ``file: key: frame k: message`` for the invalid frames (the first
        three, then how many there are in all).
    """
    bad = []
    for index in range(1, plan.count):
        try:
            plan.frame(index)
        except ConfigError as e:
            bad.append((index, {}, e.lines))
    if bad:
        raise ConfigError(report_frames(plan.path, plan.count, bad))
