#!/usr/bin/env python3
"""The mesh stage, swapped: build the cap, die and cup meshes of a scene with trimesh.

    mesh_trimesh.py SCENE -o FILE.ply [--set K=V ...] [--concentration F]
                    [--segments N] [--rings N] [--ascii]

A drop-in replacement for `stokes mesh` (docs/reference.md): it reads the scene
TOML with tomllib, applies `--set` the way stokes does (dotted key, the value
parsed as TOML, else a bare string; array elements by index), generates the
same rings and segments analytically (the triangulation documented in
crates/geometry/src/mesh.rs and, for the reflector cup, mesh/cup.rs), lets
trimesh hold and validate the meshes (cap and die watertight, consistent
winding, positive volume; the cup's open surface, closed by its opening and
the die's footprint, likewise) and writes the PLY contract of
crates/geometry/src/ply.rs (binary little-endian doubles, per-face `tag` and
`body`: 0 cap, 1 die, 2 cup). With the same resolution the volume and per-tag
areas agree with `stokes mesh` to rounding.

Only `cap.shape` cylinder | dome | box | frustum are meshed here; for `mesh`
use `stokes mesh` (which validates the user's file). Exit status 2 on bad input.
"""
import argparse
import math
import os
import sys
import tempfile
import tomllib

import numpy as np
import trimesh

TAGS = ["cap_top", "cap_side", "cap_bottom", "die_top", "die_side", "die_bottom", "substrate", "surface",
        "reflector_wall"]
CAP_TOP, CAP_SIDE, CAP_BOTTOM, DIE_TOP, DIE_SIDE, DIE_BOTTOM, SUBSTRATE, SURFACE, REFLECTOR_WALL = range(9)
DEFAULT_SEGMENTS, DEFAULT_RINGS, DEFAULT_DOME_RINGS, DEFAULT_DIE_THICKNESS_MM = 256, 16, 64, 0.0
# How deep below the floor a flat die (thickness 0) is drawn (geometry::Die::FLAT_DIE_DRAWN_DEPTH_MM).
FLAT_DIE_DRAWN_DEPTH_MM = 0.1


class SceneError(Exception):
    pass


def parse_value(raw):
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def apply_set(root, assignment):
    if "=" not in assignment:
        raise SceneError(f"--set {assignment}: expected KEY=VALUE, e.g. --set cap.height_mm=0.3")
    key, raw = assignment.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if any(not p for p in parts):
        raise SceneError(f"--set {assignment}: `{key}` is not a dotted key path")
    value = parse_value(raw.strip())
    cur = root
    for i, part in enumerate(parts):
        last = i + 1 == len(parts)
        here = ".".join(parts[:i])
        if isinstance(cur, dict):
            if last:
                cur[part] = value
                return
            cur = cur.setdefault(part, {})
        elif isinstance(cur, list):
            if not part.isdigit():
                raise SceneError(f"--set {assignment}: `{here}` is an array: index it by number")
            idx = int(part)
            if idx >= len(cur):
                raise SceneError(f"--set {assignment}: `{here}` has {len(cur)} elements, index {idx} is out of range")
            if last:
                cur[idx] = value
                return
            cur = cur[idx]
        else:
            raise SceneError(f"--set {assignment}: `{here}` is not a table, cannot set `{key}`")


def set_concentration(root, f):
    if not (math.isfinite(f) and 0.0 <= f < 1.0):
        raise SceneError(f"--concentration: a volume fraction must be in [0, 1) (0.12 = 12 %), got {f}")
    for c in root.get("cap", {}).get("components", []):
        if isinstance(c, dict) and c.get("kind") == "particles":
            c["volume_fraction"] = float(f)
            return
    raise SceneError("--concentration: the scene has no component with kind = \"particles\"")


def positive(scene_path, key, v):
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
        raise SceneError(f"{scene_path}: {key} must be a positive finite length in mm, got {v!r}")
    return float(v)


# --- meshing: mirrors crates/geometry/src/mesh.rs -------------------------

class Builder:
    def __init__(self):
        self.v, self.f, self.t = [], [], []

    def ring(self, n, rho, z):
        base = len(self.v)
        for j in range(n):
            phi = 2.0 * math.pi * j / n
            self.v.append((rho * math.cos(phi), rho * math.sin(phi), z))
        return list(range(base, base + n))

    def tri(self, a, b, c, tag):
        self.f.append((a, b, c))
        self.t.append(tag)

    def band(self, outer, inner, up, tag):
        n = len(outer)
        for j in range(n):
            k = (j + 1) % n
            a, b, c, d = outer[j], outer[k], inner[k], inner[j]
            if up:
                self.tri(a, b, c, tag)
                self.tri(a, c, d, tag)
            else:
                self.tri(a, c, b, tag)
                self.tri(a, d, c, tag)

    def fan(self, centre, ring, up, tag):
        n = len(ring)
        for j in range(n):
            k = (j + 1) % n
            if up:
                self.tri(centre, ring[j], ring[k], tag)
            else:
                self.tri(centre, ring[k], ring[j], tag)

    def disk(self, rim, radius, z, rings, up, tag):
        n = len(rim)
        outer = list(rim)
        for k in range(rings - 1, 0, -1):
            inner = self.ring(n, radius * k / rings, z)
            self.band(outer, inner, up, tag)
            outer = inner
        c = len(self.v)
        self.v.append((0.0, 0.0, z))
        self.fan(c, outer, up, tag)

    def side(self, lower, upper, tag):
        n = len(lower)
        for j in range(n):
            k = (j + 1) % n
            self.tri(lower[j], lower[k], upper[k], tag)
            self.tri(lower[j], upper[k], upper[j], tag)

    def box(self, lo, hi, top, bottom, side):
        for i in range(8):
            self.v.append((hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]))
        for q, tag in [((4, 5, 7, 6), top), ((0, 2, 3, 1), bottom), ((0, 1, 5, 4), side),
                       ((2, 6, 7, 3), side), ((0, 4, 6, 2), side), ((1, 3, 7, 5), side)]:
            self.tri(q[0], q[1], q[2], tag)
            self.tri(q[0], q[2], q[3], tag)


def mesh_cap(cap, scene_path, segments, rings):
    shape = cap.get("shape")
    g = cap.get("gap_mm", 0.0)
    if not isinstance(g, (int, float)) or not math.isfinite(g) or g < 0:
        raise SceneError(f"{scene_path}: cap.gap_mm must be a finite length >= 0 mm, got {g!r}")
    g = float(g)
    b = Builder()
    if shape in ("cylinder", "frustum"):
        if shape == "cylinder":
            r = rt = positive(scene_path, "cap.radius_mm", cap.get("radius_mm"))
        else:
            r = positive(scene_path, "cap.bottom_radius_mm", cap.get("bottom_radius_mm"))
            rt = positive(scene_path, "cap.top_radius_mm", cap.get("top_radius_mm"))
        h = positive(scene_path, "cap.height_mm", cap.get("height_mm"))
        bottom = b.ring(segments, r, g)
        top = b.ring(segments, rt, g + h)
        b.side(bottom, top, CAP_SIDE)
        b.disk(top, rt, g + h, rings, True, CAP_TOP)
        b.disk(bottom, r, g, rings, False, CAP_BOTTOM)
    elif shape == "dome":
        a = positive(scene_path, "cap.radius_mm", cap.get("radius_mm"))
        h = positive(scene_path, "cap.height_mm", cap.get("height_mm"))
        big_r = (a * a + h * h) / (2.0 * h)
        zc = g + h - big_r
        theta_max = math.acos(max(-1.0, min(1.0, (big_r - h) / big_r)))
        b.v.append((0.0, 0.0, g + h))
        upper = None
        for k in range(1, rings + 1):
            if k == rings:
                lower = b.ring(segments, a, g)
            else:
                th = theta_max * k / rings
                lower = b.ring(segments, big_r * math.sin(th), zc + big_r * math.cos(th))
            if upper is None:
                b.fan(0, lower, True, CAP_TOP)
            else:
                b.side(lower, upper, CAP_TOP)
            upper = lower
        b.disk(upper, a, g, rings, False, CAP_BOTTOM)
    elif shape == "box":
        s = cap.get("size_mm")
        if not isinstance(s, list) or len(s) != 3:
            raise SceneError(f"{scene_path}: cap.shape = \"box\" needs `cap.size_mm = [x, y, z]`")
        s = [positive(scene_path, f"cap.size_mm[{i}]", v) for i, v in enumerate(s)]
        b.box((-s[0] / 2, -s[1] / 2, g), (s[0] / 2, s[1] / 2, g + s[2]), CAP_TOP, CAP_BOTTOM, CAP_SIDE)
    elif shape == "mesh":
        raise SceneError(f"{scene_path}: cap.shape = \"mesh\": use `stokes mesh`, which validates cap.file")
    else:
        raise SceneError(f"{scene_path}: unknown cap.shape {shape!r} (cylinder | dome | box | frustum | mesh)")
    return b


def mesh_die(die, scene_path):
    size = die.get("size_mm")
    if not isinstance(size, list) or len(size) != 2:
        raise SceneError(f"{scene_path}: die.size_mm must be [w, d] in mm")
    w = positive(scene_path, "die.size_mm[0]", size[0])
    d = positive(scene_path, "die.size_mm[1]", size[1])
    t = die.get("thickness_mm", DEFAULT_DIE_THICKNESS_MM)
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
        raise SceneError(f"{scene_path}: die.thickness_mm must be a finite height in mm, 0 (the flat die top) "
                         f"or more, got {t!r}")
    # A box die stands on the floor (0 <= z <= t); a flat die is its top face at z = 0 over a drawn slab.
    z0, z1 = (0.0, float(t)) if t > 0 else (-FLAT_DIE_DRAWN_DEPTH_MM, 0.0)
    b = Builder()
    b.box((-w / 2, -d / 2, z0), (w / 2, d / 2, z1), DIE_TOP, DIE_BOTTOM, DIE_SIDE)
    return b


def mesh_cup(reflector, die, scene_path, segments):
    """The reflector cup's open surface, faces into the cup (mirrors crates/geometry/src/mesh/cup.rs):
    the wall band between the foot and rim rings, the floor around the die's footprint."""
    r0 = positive(scene_path, "reflector.bottom_radius_mm", reflector.get("bottom_radius_mm"))
    r1 = positive(scene_path, "reflector.top_radius_mm", reflector.get("top_radius_mm"))
    h = positive(scene_path, "reflector.height_mm", reflector.get("height_mm"))
    b = Builder()
    n = segments
    foot = b.ring(n, r0, 0.0)
    rim = b.ring(n, r1, h)
    for j in range(n):
        k = (j + 1) % n
        b.tri(foot[j], rim[k], foot[k], REFLECTOR_WALL)
        b.tri(foot[j], rim[j], rim[k], REFLECTOR_WALL)
    if not isinstance(die, dict):
        b.disk(foot, r0, 0.0, 1, True, SUBSTRATE)
        return b
    hx, hy = 0.5 * float(die["size_mm"][0]), 0.5 * float(die["size_mm"][1])
    outer = [b.v[i] for i in foot]
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    cross = lambda a, c: a[0] * c[1] - a[1] * c[0]
    for c in corners:
        for j in range(n):
            a, e = outer[j], outer[(j + 1) % n]
            if cross((e[0] - a[0], e[1] - a[1]), (c[0] - a[0], c[1] - a[1])) <= 1e-9 * r0 * r0:
                raise SceneError(f"{scene_path}: the die (die.size_mm = {die['size_mm']}) reaches outside the cup's "
                                 f"floor as meshed with cap.segments = {n}: give more cap.segments or a wider cup")
    same = lambda p, q: math.hypot(p[0] - q[0], p[1] - q[1]) <= 1e-12 * r0
    inner = []
    for o in outer:
        ux, uy = o[0] / r0, o[1] / r0
        s = min(hx / abs(ux) if ux != 0.0 else math.inf, hy / abs(uy) if uy != 0.0 else math.inf)
        p = (ux * s, uy * s)
        inner.append(next((c for c in corners if same(c, p)), p))
    inner_ids = []
    for p in inner:
        b.v.append((p[0], p[1], 0.0))
        inner_ids.append(len(b.v) - 1)
    corner_ids = {}
    for j in range(n):
        k = (j + 1) % n
        dj, dk = outer[j], outer[k]
        between = sorted(
            ((math.atan2(c[1], c[0]) - math.atan2(dj[1], dj[0])) % (2.0 * math.pi), ci)
            for ci, c in enumerate(corners)
            if cross(dj, c) > 0.0 and cross(c, dk) > 0.0 and not same(c, inner[j]) and not same(c, inner[k]))
        chain = [inner_ids[j]]
        for _, ci in between:
            if ci not in corner_ids:
                b.v.append((corners[ci][0], corners[ci][1], 0.0))
                corner_ids[ci] = len(b.v) - 1
            chain.append(corner_ids[ci])
        chain.append(inner_ids[k])
        s = 1 if between else 0
        b.tri(foot[j], foot[k], chain[s], SUBSTRATE)
        for i in range(len(chain) - 1):
            b.tri(foot[j] if i < s else foot[k], chain[i + 1], chain[i], SUBSTRATE)
    return b


def close_cup(m):
    """The cup turned outward and closed by a fan over each boundary loop (the opening, the die's
    footprint): a trimesh that must be a watertight volume."""
    faces = np.asarray(m.faces)[:, ::-1]
    edges = {(int(a), int(b)) for f in np.asarray(m.faces) for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    nxt = {a: b for a, b in edges if (b, a) not in edges}
    verts = [tuple(v) for v in np.asarray(m.vertices)]
    lids, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        c = len(verts)
        verts.append(tuple(np.mean([verts[i] for i in loop], axis=0)))
        lids += [(loop[i], loop[(i + 1) % len(loop)], c) for i in range(len(loop))]
    return trimesh.Trimesh(vertices=np.array(verts), faces=np.vstack([faces, np.array(lids)]), process=False,
                           validate=False)


def to_trimesh(b, what):
    m = trimesh.Trimesh(vertices=np.array(b.v, dtype=np.float64), faces=np.array(b.f, dtype=np.int64),
                        process=False, validate=False)
    closed = close_cup(m) if what == "cup" else m
    if not (closed.is_watertight and closed.is_winding_consistent and closed.volume > 0):
        raise SceneError(f"internal error: the {what} mesh is not closed and outward "
                         f"(watertight {closed.is_watertight}, winding {closed.is_winding_consistent}, "
                         f"volume {closed.volume})")
    return m


def analytic_words(cap):
    """The `comment analytic_cap` line of geometry::ply for an exact shape."""
    g = repr(float(cap.get("gap_mm", 0.0)))
    if cap["shape"] in ("cylinder", "dome"):
        return f"{cap['shape']} radius_mm={float(cap['radius_mm'])!r} height_mm={float(cap['height_mm'])!r} gap_mm={g}"
    if cap["shape"] == "frustum":
        return (f"frustum bottom_radius_mm={float(cap['bottom_radius_mm'])!r} "
                f"top_radius_mm={float(cap['top_radius_mm'])!r} height_mm={float(cap['height_mm'])!r} gap_mm={g}")
    x, y, z = (repr(float(v)) for v in cap["size_mm"])
    return f"box size_mm={x},{y},{z} gap_mm={g}"


def scene_geometry_words(scene, segments, rings):
    """The `comment scene_geometry` line of geometry::ply: the geometry keys
    the meshes are made from and the resolution used, as `stokes mesh` writes
    them (numbers by repr, which reads back exactly; trace compares values)."""
    cap = scene["cap"]
    num = lambda v: repr(float(v))
    words = [f"cap.shape={cap['shape']}"]
    if cap["shape"] in ("cylinder", "dome"):
        words += [f"cap.radius_mm={num(cap['radius_mm'])}", f"cap.height_mm={num(cap['height_mm'])}"]
    elif cap["shape"] == "frustum":
        words += [f"cap.bottom_radius_mm={num(cap['bottom_radius_mm'])}",
                  f"cap.top_radius_mm={num(cap['top_radius_mm'])}", f"cap.height_mm={num(cap['height_mm'])}"]
    else:
        words.append("cap.size_mm=" + ",".join(num(v) for v in cap["size_mm"]))
    words.append(f"cap.gap_mm={num(cap.get('gap_mm', 0.0))}")
    die = scene.get("die")
    if isinstance(die, dict):
        words.append("die.size_mm=" + ",".join(num(v) for v in die["size_mm"]))
        words.append(f"die.thickness_mm={num(die.get('thickness_mm', DEFAULT_DIE_THICKNESS_MM))}")
    else:
        words.append("die=none")
    reflector = scene.get("reflector")
    if isinstance(reflector, dict):
        words += [f"reflector.{k}={num(reflector[k])}" for k in ("bottom_radius_mm", "top_radius_mm", "height_mm")]
    words += [f"cap.segments={segments}", f"cap.rings={rings}"]
    return " ".join(words)


def ply_bytes(meshes, ascii_out, generator, analytic=None, scene_geometry=None):
    """meshes: list of (trimesh, tags array, body value). Format: geometry::ply."""
    nv = sum(len(m.vertices) for m, _, _ in meshes)
    nf = sum(len(m.faces) for m, _, _ in meshes)
    head = ["ply", f"format {'ascii' if ascii_out else 'binary_little_endian'} 1.0", "comment stokes-mesh 1",
            f"comment generator {generator}", "comment units mm"]
    head += [f"comment tag {i} {n}" for i, n in enumerate(TAGS)]
    head += ["comment body 0 cap", "comment body 1 die", "comment body 2 cup"]
    if analytic:
        head.append(f"comment analytic_cap {analytic}")
    if scene_geometry:
        head.append(f"comment scene_geometry {scene_geometry}")
    head += [f"element vertex {nv}", "property double x",
             "property double y", "property double z", f"element face {nf}",
             "property list uchar uint vertex_indices", "property uchar tag", "property uchar body", "end_header"]
    out = ("\n".join(head) + "\n").encode("ascii")
    verts = np.concatenate([np.asarray(m.vertices, dtype="<f8") for m, _, _ in meshes])
    faces, tags, bodies, base = [], [], [], 0
    for m, t, body in meshes:
        faces.append(np.asarray(m.faces) + base)
        tags.append(np.asarray(t))
        bodies.append(np.full(len(m.faces), body))
        base += len(m.vertices)
    faces, tags, bodies = np.concatenate(faces), np.concatenate(tags), np.concatenate(bodies)
    if ascii_out:
        lines = [f"{repr(float(x))} {repr(float(y))} {repr(float(z))}" for x, y, z in verts]
        lines += [f"3 {a} {b} {c} {t} {o}" for (a, b, c), t, o in zip(faces, tags, bodies)]
        return out + ("\n".join(lines) + "\n").encode("ascii")
    rec = np.zeros(nf, dtype=[("n", "u1"), ("i", "<u4", (3,)), ("tag", "u1"), ("body", "u1")])
    rec["n"], rec["i"], rec["tag"], rec["body"] = 3, faces, tags, bodies
    return out + verts.tobytes() + rec.tobytes()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--concentration", type=float)
    ap.add_argument("--segments", type=int)
    ap.add_argument("--rings", type=int)
    ap.add_argument("--ascii", action="store_true")
    a = ap.parse_args(argv)
    try:
        try:
            with open(a.scene, "rb") as fh:
                scene = tomllib.load(fh)
        except OSError as e:
            raise SceneError(f"cannot read scene file {a.scene}: {e.strerror}")
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"{a.scene}: not a valid TOML scene: {e}")
        for s in a.set:
            apply_set(scene, s)
        if a.concentration is not None:
            set_concentration(scene, a.concentration)
        cap = scene.get("cap")
        if not isinstance(cap, dict):
            raise SceneError(f"{a.scene}: the scene has no [cap] table")
        segments = a.segments or cap.get("segments") or DEFAULT_SEGMENTS
        rings = a.rings or cap.get("rings") or (DEFAULT_DOME_RINGS if cap.get("shape") == "dome" else DEFAULT_RINGS)
        if not (3 <= segments <= 65536) or not (1 <= rings <= 16384):
            raise SceneError(f"{a.scene}: cap.segments must be 3..65536 and cap.rings 1..16384, "
                             f"got {segments} and {rings}")
        if not a.output.endswith(".ply"):
            raise SceneError(f"{a.output}: the output of the mesh stage is a PLY file; name it *.ply")
        cap_b = mesh_cap(cap, a.scene, segments, rings)
        meshes = [(to_trimesh(cap_b, "cap"), cap_b.t, 0)]
        if isinstance(scene.get("die"), dict):
            die_b = mesh_die(scene["die"], a.scene)
            meshes.append((to_trimesh(die_b, "die"), die_b.t, 1))
        if isinstance(scene.get("reflector"), dict):
            cup_b = mesh_cup(scene["reflector"], scene.get("die"), a.scene, segments)
            meshes.append((to_trimesh(cup_b, "cup"), cup_b.t, 2))
        data = ply_bytes(meshes, a.ascii, f"mesh_trimesh.py (trimesh {trimesh.__version__}) {a.scene}",
                         analytic_words(cap), scene_geometry_words(scene, segments, rings))
        out_dir = os.path.dirname(os.path.abspath(a.output))
        fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".mesh_trimesh.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, a.output)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    except SceneError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    m = meshes[0][0]
    print(f"wrote {a.output} ({len(data)} bytes)")
    print(f"cap: {len(m.faces)} triangles, {len(m.vertices)} vertices, volume {m.volume:.9f} mm³")
    return 0


if __name__ == "__main__":
    sys.exit(main())
