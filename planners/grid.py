"""The elevation grid environment (paper §2.1) and its constructors.

Geometry (see docs/design.md): cell ``(x, y)`` is the closed unit square centred
on the integer point ``(x, y)``; rasters are indexed ``array[y, x]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .arrays import ValueEq
from .errors import PlanningError

__all__ = [
    "FREE",
    "SAFE",
    "RISKY",
    "BLOCKED",
    "BUFFER",
    "CLASS_NAMES",
    "DEFAULT_ALTITUDE",
    "DEFAULT_DENSITY",
    "Environment",
    "as_rng",
    "cell_inside",
    "integral",
    "builtin_map",
    "builtin_maps",
    "read_scenarios",
    "Scenario",
]

FREE, SAFE, RISKY, BLOCKED, BUFFER = 0, 1, 2, 3, 4
CLASS_NAMES = ("free", "safe", "risky", "blocked", "buffer")
#: The classes forbidden to a trajectory, as bit masks over the class codes (bit ``c`` set: class ``c``
#: is forbidden): with the safety feature blocked ∪ buffer, without it blocked alone — what
#: :meth:`Environment.forbidden` gives, for the validator kernels that read ``classes`` itself
#: (``(bits >> c) & 1``) instead of a raster made per environment and safety setting.
FORBIDDEN_BITS = {True: 1 << BLOCKED | 1 << BUFFER, False: 1 << BLOCKED}

DEFAULT_ALTITUDE = 60
#: Fraction of cells that carry an obstacle (a non-zero elevation) in random grids.
#: With elevations uniform on 1..100, 41 % of obstacles are blocked at altitude 60,
#: so ~4.9 % of cells are blocked; the 1-cell buffer then makes ~36 % impassable and
#: 91 % / 96.5 % / 99 % of 30/50/100 grids solvable between random start/goal pairs
#: (200 seeds each, `python -m benchmarks.solvable`).
DEFAULT_DENSITY = 0.12
DEFAULT_ELEVATION_RANGE = (1, 100)

_MAP_DIR = Path(__file__).parent / "data" / "maps"
_PASSABLE_MOVINGAI = frozenset(".GS")


def integral(a: np.ndarray) -> bool:
    """Whether ``a`` holds integers: an integer dtype, or finite floats with no fraction."""
    if a.dtype.kind in "iu":
        return True
    return a.dtype.kind == "f" and bool(np.all(np.isfinite(a))) and bool(np.all(a == np.round(a)))


def as_rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    """The explicit generator to draw from: a Generator is used as is, an int seeds PCG64."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        raise PlanningError("seed: an explicit int seed or np.random.Generator is required")
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise PlanningError(f"seed: expected a non-negative int or np.random.Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def _dilate_chebyshev(mask: np.ndarray, radius: int) -> np.ndarray:
    """Cells within Chebyshev distance ``radius`` of a True cell (separable square dilation)."""
    if radius <= 0 or not mask.any():
        return mask.copy()
    h, w = mask.shape
    rows = mask.copy()
    for d in range(1, radius + 1):
        if d < w:
            rows[:, d:] |= mask[:, :-d]
            rows[:, :-d] |= mask[:, d:]
    out = rows.copy()
    for d in range(1, radius + 1):
        if d < h:
            out[d:, :] |= rows[:-d, :]
            out[:-d, :] |= rows[d:, :]
    return out


def cell_inside(cell: Any, width: int, height: int, what: str) -> tuple[int, int]:
    """``cell`` as an ``(x, y)`` pair of ints inside a ``width`` x ``height`` grid; else PlanningError."""
    try:
        x, y = cell
        if any(isinstance(v, (bool, np.bool_)) or int(v) != v for v in (x, y)):
            raise ValueError
        x, y = int(x), int(y)
    except (TypeError, ValueError, OverflowError):
        raise PlanningError(f"{what}: expected an (x, y) pair of integers, got {cell!r}") from None
    if not (0 <= x < width and 0 <= y < height):
        raise PlanningError(f"{what}: cell ({x}, {y}) is outside the {width}x{height} map")
    return x, y


@dataclass(frozen=True, eq=False)
class Environment(ValueEq):
    """An elevation grid classed against the drone's altitude, with a safety buffer.

    Parameters
    ----------
    elevation : 2-D integer array, ``elevation[y, x]`` in 0..100 (0 is open ground).
    altitude : drone flight altitude; cells with ``elevation >= altitude`` are blocked.
    buffer : width in cells (Chebyshev) of the safety zone around blocked cells.
    source : how the environment was made (generator settings and seed), kept for records.

    Classes (paper §2.1 with its gaps closed): free (0), safe (1..49), risky
    (50..altitude-1), blocked (>= altitude), buffer (not blocked and within
    ``buffer`` cells of a blocked cell). Planners treat blocked and buffer as
    impassable. Cell risk (the paper's E): 0 for free ground, ``e/altitude`` for safe,
    ``1 + e/altitude`` for risky; a buffer cell keeps the risk of its elevation.

    Examples
    --------
    >>> env = Environment(np.zeros((3, 4), dtype=int))
    >>> env.shape, bool(env.classes[0, 0] == FREE)
    ((3, 4), True)
    """

    elevation: np.ndarray
    altitude: int = DEFAULT_ALTITUDE
    buffer: int = 1
    source: dict[str, Any] = field(default_factory=lambda: {"kind": "array"})
    classes: np.ndarray = field(init=False, repr=False)
    passable: np.ndarray = field(init=False, repr=False)
    risk: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        elev = np.asarray(self.elevation)
        if elev.ndim != 2:
            raise PlanningError(f"elevation: expected a 2-D array, got {elev.ndim}-D with shape {elev.shape}")
        if elev.shape[0] < 1 or elev.shape[1] < 1:
            raise PlanningError(f"elevation: empty array of shape {elev.shape}")
        if not integral(elev):
            raise PlanningError(f"elevation: expected integer values, got dtype {elev.dtype}")
        if elev.min() < 0 or elev.max() > 100:
            bad = np.argwhere((elev < 0) | (elev > 100))[0]
            raise PlanningError(
                f"elevation: values must lie in 0..100, cell (x={bad[1]}, y={bad[0]}) has {elev[bad[0], bad[1]]}"
            )
        if isinstance(self.altitude, bool) or not isinstance(self.altitude, (int, np.integer)) or not 1 <= self.altitude <= 101:
            raise PlanningError(f"altitude: expected an int in 1..101, got {self.altitude!r}")
        if isinstance(self.buffer, bool) or not isinstance(self.buffer, (int, np.integer)) or self.buffer < 0:
            raise PlanningError(f"buffer: expected a non-negative int, got {self.buffer!r}")
        elev = np.ascontiguousarray(elev, dtype=np.int16)
        elev.setflags(write=False)
        alt = int(self.altitude)
        classes = np.full(elev.shape, FREE, dtype=np.uint8)
        classes[(elev >= 1) & (elev < 50)] = SAFE
        classes[(elev >= 50) & (elev < alt)] = RISKY
        blocked = elev >= alt
        classes[blocked] = BLOCKED
        buf = _dilate_chebyshev(blocked, int(self.buffer)) & ~blocked
        classes[buf] = BUFFER
        risk = np.zeros(elev.shape, dtype=np.float64)
        safe_m = (elev >= 1) & (elev < 50) & (elev < alt)
        risky_m = (elev >= 50) & (elev < alt)
        risk[safe_m] = elev[safe_m] / alt
        risk[risky_m] = 1.0 + elev[risky_m] / alt
        passable = (classes != BLOCKED) & (classes != BUFFER)
        for arr in (classes, risk, passable):
            arr.setflags(write=False)
        object.__setattr__(self, "elevation", elev)
        object.__setattr__(self, "altitude", alt)
        object.__setattr__(self, "buffer", int(self.buffer))
        object.__setattr__(self, "source", dict(self.source))
        object.__setattr__(self, "classes", classes)
        object.__setattr__(self, "passable", passable)
        object.__setattr__(self, "risk", risk)

    # ------------------------------------------------------------------ basics
    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` of the raster."""
        return self.elevation.shape  # type: ignore[return-value]

    @property
    def width(self) -> int:
        return self.elevation.shape[1]

    @property
    def height(self) -> int:
        return self.elevation.shape[0]

    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    def forbidden(self, *, safety: bool) -> np.ndarray:
        """Mask of forbidden cells: blocked, or blocked ∪ buffer with the safety feature."""
        if safety:
            return ~self.passable
        return self.classes == BLOCKED

    def class_of(self, x: int, y: int) -> str:
        return CLASS_NAMES[int(self.classes[y, x])]

    def with_buffer(self, buffer: int) -> "Environment":
        return Environment(self.elevation, altitude=self.altitude, buffer=buffer, source=self.source)

    # ------------------------------------------------------------ constructors
    @classmethod
    def random(
        cls,
        size: int | tuple[int, int],
        seed: int | np.random.Generator,
        *,
        density: float = DEFAULT_DENSITY,
        elevation_range: tuple[int, int] = DEFAULT_ELEVATION_RANGE,
        altitude: int = DEFAULT_ALTITUDE,
        buffer: int = 1,
        keep_clear: tuple[tuple[int, int], ...] = (),
    ) -> "Environment":
        """A paper-style random grid (§2.1): obstacles i.i.d. over cells, elevations uniform.

        Each cell carries an obstacle with probability ``density``; an obstacle's
        elevation is uniform on ``elevation_range`` (inclusive); other cells are 0.
        The same ``(size, seed, settings)`` always gives the same grid: nothing about a
        later start or goal enters it.

        ``keep_clear`` alters that grid on request: each listed cell, with every cell
        within ``buffer`` of it (Chebyshev), is forced to open ground after the draw, so
        the listed cells are free (the paper's fixed start/goal runs). The cells are
        recorded in ``source["keep_clear"]``, so the record of a run says its map was
        altered; cells outside the grid raise :class:`PlanningError`.
        """
        if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
            h = w = int(size)
        elif isinstance(size, tuple) and len(size) == 2:
            w, h = int(size[0]), int(size[1])
        else:
            raise PlanningError(f"size: expected an int or (width, height), got {size!r}")
        if w < 3 or h < 3:
            raise PlanningError(f"size: must be at least 3, got {w}x{h}")
        if not 0.0 <= float(density) <= 1.0:
            raise PlanningError(f"density: expected a fraction in [0, 1], got {density!r}")
        lo, hi = (int(v) for v in elevation_range)
        if not 1 <= lo <= hi <= 100:
            raise PlanningError(f"elevation_range: expected 1 <= lo <= hi <= 100, got {elevation_range!r}")
        clear = tuple(cell_inside(c, w, h, "keep_clear") for c in keep_clear)
        seed_value = int(seed) if not isinstance(seed, np.random.Generator) else None
        rng = as_rng(seed)
        occupied = rng.random((h, w)) < density
        values = rng.integers(lo, hi + 1, size=(h, w))
        elev = np.where(occupied, values, 0).astype(np.int16)
        r = max(int(buffer), 0)
        for cx, cy in clear:
            elev[max(cy - r, 0) : cy + r + 1, max(cx - r, 0) : cx + r + 1] = 0
        source = {
            "kind": "random",
            "size": [w, h],
            "seed": seed_value,
            "density": float(density),
            "elevation_range": [lo, hi],
            "keep_clear": [list(c) for c in clear],
        }
        return cls(elev, altitude=altitude, buffer=buffer, source=source)

    @classmethod
    def from_movingai(cls, path: str | Path, *, buffer: int = 0, altitude: int = DEFAULT_ALTITUDE) -> "Environment":
        """Read a MovingAI ``.map`` file: '.', 'G', 'S' passable (elevation 0), all else 100.

        ``path`` may also name a built-in map (``"arena"``, ``"den101d"``, ...).
        """
        p = Path(path)
        if not p.exists():
            try:
                p = builtin_map(str(path))
            except PlanningError:
                raise PlanningError(f"map: no such file {str(path)!r}") from None
        try:
            text = p.read_text(encoding="ascii")
        except (OSError, UnicodeDecodeError) as exc:
            raise PlanningError(f"map: cannot read {str(p)!r}: {exc}") from None
        lines = text.splitlines()
        try:
            hdr = {}
            i = 0
            while i < len(lines) and lines[i].strip() != "map":
                parts = lines[i].split()
                if len(parts) == 2:
                    hdr[parts[0]] = parts[1]
                i += 1
            height, width = int(hdr["height"]), int(hdr["width"])
            rows = lines[i + 1 : i + 1 + height]
        except (KeyError, ValueError):
            raise PlanningError(f"map: {str(p)!r} is not a MovingAI .map file (missing type/height/width/map header)") from None
        if len(rows) != height or any(len(r) < width for r in rows):
            raise PlanningError(f"map: {str(p)!r} declares {width}x{height} but its rows do not match")
        grid = np.array([[0 if ch in _PASSABLE_MOVINGAI else 100 for ch in r[:width]] for r in rows], dtype=np.int16)
        return cls(grid, altitude=altitude, buffer=buffer, source={"kind": "movingai", "map": p.name})

    @classmethod
    def from_geotiff(cls, path: str | Path, *, altitude: int, band: int = 1, buffer: int = 1,
                     reference: float | None = None) -> "Environment":
        """Read a DEM/DSM GeoTIFF: heights above ``reference`` (default the raster's minimum), nodata blocked.

        See :mod:`planners.geotiff` (rules, units, the choice of reference); PlanningError for an
        altitude outside 1..100 metres or an unreadable raster.
        """
        from .geotiff import check_altitude, read_elevation

        alt = check_altitude(altitude)
        elev, source = read_elevation(path, band=band, reference=reference)
        return cls(elev, altitude=alt, buffer=buffer, source=source)

    @classmethod
    def from_ascii(cls, text: str, *, buffer: int = 0, altitude: int = DEFAULT_ALTITUDE) -> "Environment":
        """A tiny map from ASCII art: '.' open, '#' blocked, 's' safe (30), 'r' risky (55).

        Handy for tests and docs; ``S``/``G`` are open ground too.
        """
        rows = [r.strip() for r in text.strip().splitlines() if r.strip()]
        table = {".": 0, "S": 0, "G": 0, "#": 100, "s": 30, "r": 55}
        try:
            grid = np.array([[table[c] for c in r] for r in rows], dtype=np.int16)
        except (KeyError, ValueError) as exc:
            raise PlanningError(f"ascii map: unknown character or ragged rows ({exc})") from None
        return cls(grid, altitude=altitude, buffer=buffer, source={"kind": "ascii", "text": "\n".join(rows)})

    # ----------------------------------------------------------- start / goal
    def random_start_goal(
        self, seed: int | np.random.Generator, *, min_distance: float | None = None
    ) -> tuple[tuple[int, int], tuple[int, int]]:
        """Two distinct free, non-buffer cells drawn uniformly (start, goal).

        ``min_distance`` (default: half the smaller side) keeps runs non-trivial; it is
        relaxed to the largest distance available if no pair is that far apart.
        """
        rng = as_rng(seed)
        ys, xs = np.nonzero(self.classes == FREE)
        if len(xs) < 2:
            raise PlanningError("start/goal: the environment has fewer than two free, non-buffer cells")
        if min_distance is None:
            min_distance = min(self.shape) / 2.0
        for _ in range(200):
            i, j = rng.choice(len(xs), size=2, replace=False)
            if np.hypot(xs[i] - xs[j], ys[i] - ys[j]) >= min_distance:
                return (int(xs[i]), int(ys[i])), (int(xs[j]), int(ys[j]))
        i = int(rng.integers(len(xs)))
        d = np.hypot(xs - xs[i], ys - ys[i])
        j = int(np.argmax(d))
        if j == i:
            raise PlanningError("start/goal: no two distinct free cells")
        return (int(xs[i]), int(ys[i])), (int(xs[j]), int(ys[j]))

    # --------------------------------------------------------------- records
    def to_dict(self) -> dict[str, Any]:
        return {"altitude": self.altitude, "buffer": self.buffer, "source": self.source, "shape": list(self.shape)}


def builtin_maps() -> list[str]:
    """Names of the MovingAI maps shipped with the package."""
    return sorted(p.stem for p in _MAP_DIR.glob("*.map"))


def builtin_map(name: str) -> Path:
    p = _MAP_DIR / (name if name.endswith(".map") else name + ".map")
    if not p.exists():
        raise PlanningError(f"map: no built-in map {name!r}; known: {', '.join(builtin_maps())}")
    return p


@dataclass(frozen=True)
class Scenario:
    """One MovingAI scenario line: start, goal and the octile optimum."""

    bucket: int
    map: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def read_scenarios(path: str | Path) -> list[Scenario]:
    """Read a MovingAI ``.scen`` file (version 1).

    ``path`` may also be a ``.map`` file (its ``.map.scen`` beside it is read) or a
    built-in map name.
    """
    p = Path(path)
    if p.suffix == ".map":
        p = p.with_name(p.name + ".scen")
    if not p.exists():
        cand = _MAP_DIR / (str(path) if str(path).endswith(".scen") else f"{Path(str(path)).stem}.map.scen")
        if not cand.exists():
            raise PlanningError(f"scenario: no such file {str(path)!r}")
        p = cand
    out: list[Scenario] = []
    for n, line in enumerate(p.read_text().splitlines()):
        parts = line.split("\t") if "\t" in line else line.split()
        if n == 0 and parts and parts[0] == "version":
            continue
        if len(parts) < 9:
            continue
        try:
            out.append(
                Scenario(
                    int(parts[0]), parts[1], int(parts[2]), int(parts[3]),
                    (int(parts[4]), int(parts[5])), (int(parts[6]), int(parts[7])), float(parts[8]),
                )
            )
        except ValueError:
            raise PlanningError(f"scenario: {str(p)!r} line {n + 1} is malformed: {line!r}") from None
    return out
