"""The ``[dataset]`` table: how many frames, what varies per frame, what is swept.

Every key of ``vary`` and ``sweep`` is a dotted config key (quoted in TOML,
``"camera.lens.f_number"``). ``vary`` takes exactly one distribution per key:

``uniform = [lo, hi]``
    Uniform on ``[lo, hi)``; ``lo`` and ``hi`` may be equal-length lists
    (element-wise, e.g. an object position).
``log_uniform = [lo, hi]``
    ``exp`` of a uniform on ``[ln lo, ln hi)``, ``0 < lo``.
``normal = [mean, sigma]``
    Gaussian, ``sigma >= 0``; means and sigmas may be lists.
``choice = [a, b, ...]``
    One of the values, each with the same probability (any TOML values).
``orbit = { target, radius, azimuth_deg, elevation_deg }``
    Only for ``camera.position`` (or a rig body's ``rig.position``, which then sets ``rig.look_at``): a point on a spherical cap around
    ``target`` (metres), uniform in azimuth and in *area* on the cap
    (sin(elevation) uniform), at a distance uniform in ``radius`` (metres).
    Each of ``radius``, ``azimuth_deg`` and ``elevation_deg`` is a number
    (fixed) or ``[lo, hi]``. The pole is world +y; azimuth 0 is on the +z
    side of the target, growing towards +x. Sets ``camera.look_at = target``.

``sphere_cap = { centre, radius_m, polar_max_deg, axis }``
    A point on a spherical cap (a light's position, an object's, or with
    the default ``centre = [0, 0, 0]`` and ``radius_m = 1`` a direction
    such as the sun's): uniform in area on the cap of the sphere of radius
    ``radius_m`` (a number or ``[lo, hi]``, uniform) about ``centre``, within
    ``polar_max_deg`` of ``axis`` (default world +y).
``hsv = { hue_deg, saturation, value }``
    An RGB colour (a material's ``color``) whose HSV (of the linear RGB
    values, Python's :func:`colorsys.hsv_to_rgb`) is uniform in the given
    ranges; each a number or ``[lo, hi]``; the hue wraps at 360 degrees
    (``[-30, 30]`` is the reds).
``subset = { of = [a, b, ...], count = [lo, hi] }``
    A list of ``k`` different items of ``of`` (in ``of``'s order), ``k``
    uniform on the integers ``lo..hi`` (or fixed), every ``k``-subset
    equally likely: ``scene.lights_on``, the lights that shine.
``files = "glob"``
    One of the files the glob matches (relative to the config's folder,
    sorted, equally likely): an image texture's or an envmap's ``file``.

``camera.look_at`` takes a table with ``object`` instead
(:class:`ObjectView`): views that see an object.

``sweep`` maps keys to lists of values; the grid is their product (the last
key changes fastest). Without ``frames`` the dataset is one frame per grid
point; with ``frames`` it walks the grid ``frames`` times (frame ``i`` takes
grid point ``i mod G``), ``frames x G`` frames in all.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Optional, Union

from pydantic import Field, model_validator

from ..validation import Strict, Vec3, typed_union

Value = Union[float, Annotated[list[float], Field(min_length=1)]]
Pair = Annotated[list[Value], Field(min_length=2, max_length=2)]


def _as_list(v) -> list[float]:
    return v if isinstance(v, list) else [v]


def _check_pair(pair, what: str):
    """Both ends numbers or both lists of the same length; returns ([lo...], [hi...])."""
    a, b = pair
    if isinstance(a, list) != isinstance(b, list) or len(_as_list(a)) != len(_as_list(b)):
        raise ValueError(f"{what}: both ends must be numbers or lists of the same length (got {pair})")
    return _as_list(a), _as_list(b)


Span = Union[float, Annotated[list[float], Field(min_length=2, max_length=2)]]


def span(v: float | list[float]) -> tuple[float, float]:
    """``(lo, hi)`` of a fixed number or a ``[lo, hi]`` pair."""
    return (v, v) if isinstance(v, float) else (v[0], v[1])


def check_shell(radius_key: str, radius, elevation_deg, azimuth_deg) -> None:
    """Refuse a shell of camera positions (an orbit, a view's tries) whose spans are out of order or range.

    ``radius`` (m) must be > 0, ``elevation_deg`` within (-90, 90), each
    span ``lo <= hi``; ``radius_key`` names the radius in the message.
    """
    r0, r1 = span(radius)
    if not 0 < r0 <= r1:
        raise ValueError(f"{radius_key} must be > 0 with lo <= hi (got {radius})")
    e0, e1 = span(elevation_deg)
    if not -90 < e0 <= e1 < 90:
        raise ValueError(f"elevation_deg must lie in (-90, 90) with lo <= hi (got {elevation_deg})")
    a0, a1 = span(azimuth_deg)
    if a0 > a1:
        raise ValueError(f"azimuth_deg needs lo <= hi (got {azimuth_deg})")


class Orbit(Strict):
    target: Vec3
    radius: Span
    azimuth_deg: Span = 0.0
    elevation_deg: Span = 0.0

    @model_validator(mode="after")
    def _ranges(self):
        check_shell("radius", self.radius, self.elevation_deg, self.azimuth_deg)
        return self


class SphereCap(Strict):
    centre: Vec3 = [0.0, 0.0, 0.0]
    radius_m: Span = 1.0
    polar_max_deg: Annotated[float, Field(gt=0, le=180)]
    axis: Vec3 = [0.0, 1.0, 0.0]

    @model_validator(mode="after")
    def _ranges(self):
        r0, r1 = span(self.radius_m)
        if not 0 < r0 <= r1:
            raise ValueError(f"radius_m must be > 0 with lo <= hi (got {self.radius_m})")
        if not any(self.axis):
            raise ValueError("axis must not be zero")
        return self


Unit = Union[Annotated[float, Field(ge=0, le=1)], Annotated[list[Annotated[float, Field(ge=0, le=1)]], Field(min_length=2, max_length=2)]]


class HSV(Strict):
    hue_deg: Span = [0.0, 360.0]
    saturation: Unit = [0.0, 1.0]
    value: Unit = [0.0, 1.0]

    @model_validator(mode="after")
    def _ranges(self):
        for name in ("hue_deg", "saturation", "value"):
            lo, hi = span(getattr(self, name))
            if lo > hi:
                raise ValueError(f"{name} needs lo <= hi (got {getattr(self, name)})")
        return self


class Subset(Strict):
    of: Annotated[list[Any], Field(min_length=1)]
    count: Union[Annotated[int, Field(ge=0)], Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=2, max_length=2)]]

    @property
    def counts(self) -> tuple[int, int]:
        return (self.count, self.count) if isinstance(self.count, int) else tuple(self.count)

    @model_validator(mode="after")
    def _ranges(self):
        lo, hi = self.counts
        if not lo <= hi <= len(self.of):
            raise ValueError(f"count must be lo <= hi <= {len(self.of)} (the items of of; got {self.count})")
        return self


class ObjectView(Strict):
    """``camera.look_at = { object = ... }``: camera poses that see an object, checked on its rendered masks.

    Each try puts the camera on the spherical shell about the target's
    centre (its bounding-box centre in the frame, as the renderer has it)
    at a distance uniform in ``distance_m``, azimuth uniform in
    ``azimuth_deg`` and sin(elevation) uniform in ``elevation_deg`` (as
    ``orbit``), looking at the centre; it is kept when the target's
    visible pixels over its amodal pixels (the object alone, inside the
    image) reach ``min_visible_fraction`` and number at least
    ``min_pixels``. ``object`` is a name or a glob over the scene's object
    names; ``pick = "random"`` draws one matching object per frame,
    ``"all"`` looks at the centre of all of them and asks it of each.
    After ``tries`` failed tries the frame is refused (``on_failure =
    "refuse"``) or rendered from its best try (``"best"``, the fraction
    recorded in the frame's JSON).
    """

    object: Annotated[str, Field(min_length=1)]
    pick: Literal["random", "all"] = "random"
    distance_m: Span
    azimuth_deg: Span = [-180.0, 180.0]
    elevation_deg: Span = [0.0, 60.0]
    min_visible_fraction: Annotated[float, Field(ge=0, le=1)] = 0.3
    min_pixels: Annotated[int, Field(ge=1)] = 1
    tries: Annotated[int, Field(ge=1, le=1000)] = 20
    on_failure: Literal["refuse", "best"] = "refuse"

    @property
    def orbit(self) -> "Orbit":
        """The shell a try is drawn from, about the origin (the target's centre is added per frame)."""
        return Orbit(target=[0.0, 0.0, 0.0], radius=self.distance_m, azimuth_deg=self.azimuth_deg, elevation_deg=self.elevation_deg)

    @model_validator(mode="after")
    def _ranges(self):
        check_shell("distance_m", self.distance_m, self.elevation_deg, self.azimuth_deg)
        return self


DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "choice", "orbit", "sphere_cap", "hsv", "subset", "files")
#: the keys an orbit may place (it also sets the matching look_at)
ORBIT_KEYS = ("camera.position", "rig.position")


class Vary(Strict):
    """One distribution (exactly one of the fields)."""

    uniform: Optional[Pair] = None
    log_uniform: Optional[Pair] = None
    normal: Optional[Pair] = None
    choice: Optional[Annotated[list[Any], Field(min_length=1)]] = None
    orbit: Optional[Orbit] = None
    sphere_cap: Optional[SphereCap] = None
    hsv: Optional[HSV] = None
    subset: Optional[Subset] = None
    files: Optional[Annotated[str, Field(min_length=1)]] = None

    @property
    def kind(self) -> str:
        return next(k for k in DISTRIBUTIONS if getattr(self, k) is not None)

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in DISTRIBUTIONS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(DISTRIBUTIONS)} (got {', '.join(given) or 'none'})")
        kind = given[0]
        if kind in ("uniform", "log_uniform"):
            lo, hi = _check_pair(getattr(self, kind), kind)
            if any(a > b for a, b in zip(lo, hi)):
                raise ValueError(f"{kind} needs lo <= hi (got {getattr(self, kind)})")
            if kind == "log_uniform" and min(lo) <= 0:
                raise ValueError(f"log_uniform needs lo > 0 (got {self.log_uniform})")
        elif kind == "normal":
            _, sigma = _check_pair(self.normal, "normal")
            if min(sigma) < 0:
                raise ValueError(f"normal is [mean, sigma] with sigma >= 0 (got {self.normal})")
        return self


#: the prefix of a placed group's material keys, ``placement.groups.<name>.material.<field>``: drawn per
#: placed object (render.dataset.placed_materials), not set in the frame's config
PLACED_PREFIX = "placement.groups."
#: the key a view of an object (:class:`ObjectView`) sets, with ``camera.position``
VIEW_KEY = "camera.look_at"
Distribution = typed_union({"table": Vary, "view": ObjectView}, "a table with one distribution",
                           pick=lambda v: ("view" if "object" in v else "table") if isinstance(v, dict) else None)


class DatasetCfg(Strict):
    frames: Optional[Annotated[int, Field(ge=1, le=10_000_000)]] = None
    vary: dict[str, Distribution] = {}
    sweep: dict[str, Annotated[list[Any], Field(min_length=1)]] = {}

    @model_validator(mode="after")
    def _keys(self):
        both = sorted(set(self.vary) & set(self.sweep))
        if both:
            raise ValueError(f"{both[0]!r} is both varied and swept")
        if self.frames is None and not self.sweep:
            raise ValueError("give frames (or a sweep, whose grid sets the number of frames)")
        for key, v in self.vary.items():
            if isinstance(v, ObjectView):
                if key != VIEW_KEY:
                    raise ValueError(f"a table with object places the camera: use it for {VIEW_KEY!r} (got {key!r})")
                if "camera.position" in self.vary or "camera.position" in self.sweep:
                    raise ValueError(f"camera.position is set by the view of {VIEW_KEY}: do not vary it too")
                continue
            if v.orbit is not None and key not in ORBIT_KEYS:
                raise ValueError(f"orbit places the camera: use it for 'camera.position' or a rig's 'rig.position' (got {key!r})")
        for key in ORBIT_KEYS:
            target = key.rsplit(".", 1)[0] + ".look_at"
            if isinstance(self.vary.get(key), Vary) and self.vary[key].orbit is not None and (target in self.vary or target in self.sweep):
                raise ValueError(f"{target} is set by the orbit of {key}: do not vary it too")
        return self
