#!/usr/bin/env python3
"""Convert a glimpse glTF 2.0 scene into a Mitsuba 3 scene (dict or XML).

Benchmark peer only (never run in CI). The mapping follows the material contract of
docs/scenes.md exactly:

  glTF material                              -> Mitsuba 3
  metallic 0, no transmission                -> twosided(diffuse, reflectance = baseColor)
  metallic 1, roughness 0                    -> twosided(conductor, material 'none',
                                                 specular_reflectance = baseColor)
  metallic 1, roughness r > 0                -> twosided(roughconductor, ggx, alpha = r^2,
                                                 material 'none', specular_reflectance = baseColor,
                                                 sample_visible)
  KHR_materials_transmission 1, roughness 0  -> dielectric(int_ior = KHR_materials_ior.ior (1.5),
                                                 ext_ior = 1) -- not twosided
  emissiveFactor x emissive_strength > 0     -> 'area' emitter (one-sided, front = CCW winding)
                                                 on the shape; its BSDF is the material's BSDF
  KHR_lights_punctual point                  -> 'point' emitter, intensity = color x intensity (W/sr)
  perspective camera node                    -> 'perspective' sensor, fov_axis 'y', fov = yfov
  integrator                                 -> 'path' (max_depth, rr_depth, hide_emitters false)
  sampler                                    -> 'independent' (spp, seed)
  film                                       -> 'hdrfilm', box filter, rgb, float32

Everything outside the contract (textures, metallic strictly between 0 and 1, partial or rough
transmission, spot/directional lights, ...) is mapped to the nearest contract material with a
warning naming the material and what it became (or an error with ``strict=True``).

Usage as a library::

    import gltf_to_mitsuba as g2m
    d = g2m.load_scene_dict("scene.gltf", spp=256, max_depth=8)
    scene = mi.load_dict(d)

CLI (writes XML + one binary PLY per mesh primitive, for inspection)::

    python3 gltf_to_mitsuba.py scene.gltf -o out/scene.xml --spp 256 --max-depth 8
"""

from __future__ import annotations

import argparse
import base64
import json
import math
import os
import re
import struct
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

DEFAULT_VARIANT = "scalar_rgb"

# ----------------------------------------------------------------------------------------------
# glTF parsing (json + base64 + numpy only)
# ----------------------------------------------------------------------------------------------

_COMPONENT_DTYPES = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_TYPE_COUNTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class ConversionError(Exception):
    """The glTF file cannot be mapped onto the material contract."""


@dataclass
class MaterialSpec:
    """A glTF material mapped onto the contract (plain data, no Mitsuba objects)."""

    name: str
    kind: str  # 'diffuse' | 'mirror' | 'glossy' | 'glass'
    base_color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    alpha: float = 0.0  # GGX alpha = roughness^2 (glossy only)
    ior: float = 1.5  # glass only
    emission: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def is_emitter(self) -> bool:
        return max(self.emission) > 0.0


@dataclass
class MeshData:
    name: str
    node: int
    primitive: int
    positions: np.ndarray  # (V, 3) float64, world space
    normals: np.ndarray | None  # (V, 3) float64, world space, unit length; None = face normals
    faces: np.ndarray  # (F, 3) uint32, CCW seen from the front
    material: MaterialSpec


@dataclass
class PointLightData:
    name: str
    position: np.ndarray
    intensity: tuple[float, float, float]  # W/sr


@dataclass
class CameraData:
    name: str
    world_from_camera: np.ndarray  # 4x4
    yfov: float  # radians
    aspect_ratio: float | None
    znear: float | None


@dataclass
class GltfScene:
    path: str
    meshes: list[MeshData]
    point_lights: list[PointLightData]
    camera: CameraData
    default_resolution: tuple[int, int] | None
    warnings: list[str] = field(default_factory=list)
    degenerate_triangles: int = 0

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = [m.positions for m in self.meshes] + [l.position[None, :] for l in self.point_lights]
        pts.append(self.camera.world_from_camera[:3, 3][None, :])
        allp = np.concatenate(pts, axis=0)
        return allp.min(axis=0), allp.max(axis=0)


def _read_gltf_json(path: str) -> tuple[dict, bytes | None]:
    """Return (json, glb_bin_chunk)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":  # binary container
        _magic, _version, length = struct.unpack_from("<III", data, 0)
        off, doc, bin_chunk = 12, None, None
        while off < length:
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8 : off + 8 + clen]
            if ctype == 0x4E4F534A:
                doc = json.loads(chunk.decode("utf-8"))
            elif ctype == 0x004E4942:
                bin_chunk = chunk
            off += 8 + clen
        if doc is None:
            raise ConversionError(f"{path}: GLB without JSON chunk")
        return doc, bin_chunk
    return json.loads(data.decode("utf-8")), None


def _load_buffers(doc: dict, path: str, glb_bin: bytes | None) -> list[bytes]:
    out = []
    base_dir = os.path.dirname(os.path.abspath(path))
    for i, buf in enumerate(doc.get("buffers", [])):
        uri = buf.get("uri")
        if uri is None:
            if glb_bin is None:
                raise ConversionError(f"{path}: buffer {i} has no uri and there is no GLB chunk")
            out.append(glb_bin)
        elif uri.startswith("data:"):
            header, _, payload = uri.partition(",")
            if ";base64" not in header:
                raise ConversionError(f"{path}: buffer {i}: only base64 data URIs are supported")
            out.append(base64.b64decode(payload))
        else:
            from urllib.parse import unquote

            with open(os.path.join(base_dir, unquote(uri)), "rb") as f:
                out.append(f.read())
    return out


def _read_accessor(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    dtype = np.dtype(_COMPONENT_DTYPES[acc["componentType"]]).newbyteorder("<")
    ncomp = _TYPE_COUNTS[acc["type"]]
    count = acc["count"]
    if "bufferView" in acc:
        bv = doc["bufferViews"][acc["bufferView"]]
        buf = buffers[bv["buffer"]]
        offset = bv.get("byteOffset", 0) + acc.get("byteOffset", 0)
        elem = dtype.itemsize * ncomp
        stride = bv.get("byteStride") or elem
        if count == 0:
            arr = np.zeros((0, ncomp), dtype=dtype)
        else:
            arr = np.ndarray(
                shape=(count, ncomp),
                dtype=dtype,
                buffer=buf,
                offset=offset,
                strides=(stride, dtype.itemsize),
            ).copy()
    else:
        arr = np.zeros((count, ncomp), dtype=dtype)
    sparse = acc.get("sparse")
    if sparse:
        n = sparse["count"]
        ii, vv = sparse["indices"], sparse["values"]
        ibv = doc["bufferViews"][ii["bufferView"]]
        idt = np.dtype(_COMPONENT_DTYPES[ii["componentType"]]).newbyteorder("<")
        idx = np.frombuffer(
            buffers[ibv["buffer"]], dtype=idt, count=n,
            offset=ibv.get("byteOffset", 0) + ii.get("byteOffset", 0),
        )
        vbv = doc["bufferViews"][vv["bufferView"]]
        vals = np.frombuffer(
            buffers[vbv["buffer"]], dtype=dtype, count=n * ncomp,
            offset=vbv.get("byteOffset", 0) + vv.get("byteOffset", 0),
        ).reshape(n, ncomp)
        arr[idx.astype(np.int64)] = vals
    if acc.get("normalized") and dtype.kind in "iu":
        info = np.iinfo(dtype)
        arr = np.maximum(arr.astype(np.float64) / info.max, -1.0)
    return arr


def _quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    m = np.eye(4)
    t = node.get("translation", [0.0, 0.0, 0.0])
    r = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    s = node.get("scale", [1.0, 1.0, 1.0])
    m[:3, :3] = _quat_to_matrix(r) @ np.diag(np.asarray(s, dtype=np.float64))
    m[:3, 3] = t
    return m


def _warn(warnings: list[str], msg: str) -> None:
    warnings.append(msg)


_SUPPORTED_MATERIAL_EXTENSIONS = {"KHR_materials_transmission", "KHR_materials_ior",
                                  "KHR_materials_emissive_strength"}


def map_material(mat: dict | None, index: int | None, src: str, warnings: list[str],
                 strict: bool = False) -> MaterialSpec:
    """Map one glTF material onto the contract (docs/scenes.md), with glimpse's loader's decisions
    (src/scene/load.rs): factors clamped to [0, 1] (an emissiveFactor above 1 is kept);
    metallic and transmission strictly between 0 and 1 go to the nearer end (1/2 counts as 1);
    a metal ignores transmission; rough transmission and an ior below 1 are errors; a primitive
    without material is white diffuse."""

    def problem(msg: str) -> None:
        if strict:
            raise ConversionError(msg)
        _warn(warnings, msg)

    if mat is None:
        problem(f"{src}: a primitive has no material: white diffuse ('default material', as "
                f"glimpse)")
        return MaterialSpec(name="default material", kind="diffuse")
    name = mat.get("name") or f"material {index}"
    where = f"{src}: material '{name}' (material {index})"
    pbr = mat.get("pbrMetallicRoughness", {})
    ext = mat.get("extensions", {})
    base_a = [float(c) for c in pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])]
    metallic = float(pbr.get("metallicFactor", 1.0))
    roughness = float(pbr.get("roughnessFactor", 1.0))
    transmission = float(ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0.0))
    ior = float(ext.get("KHR_materials_ior", {}).get("ior", 1.5))
    emissive = [float(c) for c in mat.get("emissiveFactor", [0.0, 0.0, 0.0])]
    strength = float(ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0))
    allv = base_a + [metallic, roughness, transmission, strength] + emissive
    if not all(math.isfinite(v) for v in allv):
        raise ConversionError(f"{where}: a factor is not finite")

    def clamp01(v: float, what: str) -> float:
        c = min(max(v, 0.0), 1.0)
        if c != v:
            problem(f"{where}: {what} {v} clamped to {c}")
        return c

    base = [min(max(c, 0.0), 1.0) for c in base_a[:3]]
    if base != base_a[:3]:
        problem(f"{where}: baseColorFactor {base_a[:3]} clamped to {base}")
    metallic = clamp01(metallic, "metallicFactor")
    roughness = clamp01(roughness, "roughnessFactor")
    transmission = clamp01(transmission, "transmissionFactor")
    if min(emissive) < 0.0:
        problem(f"{where}: negative emissiveFactor {emissive} clamped to 0")
        emissive = [max(c, 0.0) for c in emissive]
    if max(emissive) > 1.0:
        problem(f"{where}: emissiveFactor {emissive} exceeds [0, 1]: used as is (as glimpse)")
    if strength < 0.0:
        problem(f"{where}: emissiveStrength {strength} clamped to 0")
        strength = 0.0
    emission = tuple(c * strength for c in emissive)

    tex = [t for t in ("baseColorTexture", "metallicRoughnessTexture") if t in pbr]
    tex += [t for t in ("normalTexture", "occlusionTexture", "emissiveTexture") if t in mat]
    if "transmissionTexture" in ext.get("KHR_materials_transmission", {}):
        tex.append("transmissionTexture")
    if tex:
        problem(f"{where}: textures ignored ({', '.join(tex)}): the factors are used")
    if mat.get("alphaMode", "OPAQUE") != "OPAQUE" or (len(base_a) > 3 and base_a[3] < 1.0):
        problem(f"{where}: alpha ignored: the surface is opaque")
    for e in ext:
        if e not in _SUPPORTED_MATERIAL_EXTENSIONS:
            problem(f"{where}: extension {e} ignored")

    is_metal = metallic >= 0.5
    if 0.0 < metallic < 1.0:
        problem(f"{where}: metallicFactor {metallic} is between 0 and 1: mapped to "
                f"{int(is_metal)}")
    transmits = transmission >= 0.5
    if 0.0 < transmission < 1.0:
        problem(f"{where}: transmissionFactor {transmission} is between 0 and 1: mapped to "
                f"{int(transmits)}")
    if is_metal:
        if transmits:
            problem(f"{where}: transmission ignored: the material is metallic")
        kind = "mirror" if roughness == 0.0 else "glossy"
    elif transmits:
        if roughness > 0.0:
            raise ConversionError(f"{where}: rough transmission (roughness {roughness}) is not "
                                  f"supported (glimpse refuses it too)")
        if not ior >= 1.0:
            raise ConversionError(f"{where}: KHR_materials_ior ior {ior} is below 1")
        if base != [1.0, 1.0, 1.0]:
            problem(f"{where}: baseColorFactor tint {base} ignored: the smooth dielectric is clear")
        kind = "glass"
    else:
        kind = "diffuse"
    alpha = roughness * roughness if kind == "glossy" else 0.0
    return MaterialSpec(name=name, kind=kind, base_color=tuple(base), alpha=alpha, ior=ior,
                        emission=emission)


def _triangles_from_primitive(prim: dict, doc: dict, buffers, nverts: int, where: str,
                              warnings: list[str]) -> np.ndarray | None:
    mode = prim.get("mode", 4)
    if "indices" in prim:
        idx = _read_accessor(doc, buffers, prim["indices"]).reshape(-1).astype(np.int64)
    else:
        idx = np.arange(nverts, dtype=np.int64)
    if mode == 4:
        n = len(idx) // 3
        return idx[: 3 * n].reshape(n, 3)
    if mode == 5:  # strip
        tris = []
        for i in range(len(idx) - 2):
            a, b, c = idx[i], idx[i + 1], idx[i + 2]
            tris.append((a, b, c) if i % 2 == 0 else (b, a, c))
        return np.array(tris, dtype=np.int64).reshape(-1, 3)
    if mode == 6:  # fan
        tris = [(idx[0], idx[i], idx[i + 1]) for i in range(1, len(idx) - 1)]
        return np.array(tris, dtype=np.int64).reshape(-1, 3)
    _warn(warnings, f"{where}: primitive mode {mode} (points/lines) skipped")
    return None


def _sanitize(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return s if s and not s[0].isdigit() else "_" + s


def _resolution_from_extras(extras, where: str, warnings: list[str]):
    if not isinstance(extras, dict) or ("width" not in extras and "height" not in extras):
        return None
    if "width" not in extras or "height" not in extras:
        _warn(warnings, f"{where}: width and height must be given together: ignored")
        return None
    try:
        w, h = extras["width"], extras["height"]
        if float(w) != int(w) or float(h) != int(h) or int(w) <= 0 or int(h) <= 0:
            raise ValueError
        return int(w), int(h)
    except (TypeError, ValueError):
        _warn(warnings, f"{where}: width/height not positive integers: ignored")
        return None


def parse_gltf(path: str, strict: bool = False) -> GltfScene:
    """Parse a glTF 2.0 file into world-space meshes, point lights and the camera.

    Geometry follows glimpse's loader: world positions, normals by the inverse transpose,
    winding swapped under a mirroring (det < 0) transform, triangles with area below
    1e-12 * (scene bbox diagonal)^2 skipped, NaN/zero normals replaced by the triangle's
    geometric normal at that corner (such primitives are un-indexed so each corner keeps its
    own normal).
    """
    doc, glb_bin = _read_gltf_json(path)
    src = os.path.basename(path)
    warnings: list[str] = []
    buffers = _load_buffers(doc, path, glb_bin)
    materials_json = doc.get("materials", [])
    mat_cache: dict[int | None, MaterialSpec] = {}

    def material(i: int | None) -> MaterialSpec:
        if i not in mat_cache:
            mat_cache[i] = map_material(materials_json[i] if i is not None else None, i, src,
                                        warnings, strict)
        return mat_cache[i]

    lights_json = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    scene_index = doc.get("scene", 0)
    scenes = doc.get("scenes", [])
    if scenes:
        scene = scenes[scene_index]
        roots = scene.get("nodes", [])
    else:
        scene = {}
        roots = list(range(len(doc.get("nodes", []))))
    default_res = _resolution_from_extras(scene.get("extras"), f"{src}: scene extras", warnings)
    if default_res is None:
        default_res = _resolution_from_extras(doc.get("asset", {}).get("extras"),
                                              f"{src}: asset extras", warnings)

    # (name, node, primitive, positions, normals-or-None, faces, material index)
    pending: list[tuple] = []
    lights: list[PointLightData] = []
    cameras: list[CameraData] = []
    nodes = doc.get("nodes", [])

    stack = [(r, np.eye(4)) for r in reversed(roots)]
    while stack:
        ni, parent = stack.pop()
        node = nodes[ni]
        world = parent @ _local_matrix(node)
        nname = node.get("name") or f"node{ni}"
        for c in reversed(node.get("children", [])):
            stack.append((c, world))

        if "camera" in node:
            cam = doc["cameras"][node["camera"]]
            if cam.get("type") != "perspective":
                raise ConversionError(f"{src}: camera of node '{nname}' is {cam.get('type')}: "
                                      f"only perspective cameras (glimpse refuses it too)")
            p = cam["perspective"]
            cameras.append(CameraData(nname, world, float(p["yfov"]), p.get("aspectRatio"),
                                      p.get("znear")))

        light_ref = node.get("extensions", {}).get("KHR_lights_punctual")
        if light_ref is not None:
            lj = lights_json[light_ref["light"]]
            lname = lj.get("name") or f"light{light_ref['light']}"
            if lj.get("type") != "point":
                raise ConversionError(f"{src}: light '{lname}' is {lj.get('type')}: only point "
                                      f"lights are supported (glimpse refuses it too)")
            color = [float(c) for c in lj.get("color", [1.0, 1.0, 1.0])]
            inten = float(lj.get("intensity", 1.0))
            if "range" in lj:
                _warn(warnings, f"{src}: light '{lname}': range ignored (inverse-square falloff)")
            ii = tuple(c * inten for c in color)
            if max(ii) <= 0.0:
                _warn(warnings, f"{src}: light '{lname}' has zero intensity: ignored")
            else:
                lights.append(PointLightData(lname, world[:3, 3].copy(), ii))

        if "mesh" in node:
            mesh = doc["meshes"][node["mesh"]]
            m3 = world[:3, :3]
            det = np.linalg.det(m3)
            # cofactor matrix = det * M^-T, defined for singular M (as glimpse)
            cof = np.stack([np.cross(m3[:, 1], m3[:, 2]), np.cross(m3[:, 2], m3[:, 0]),
                            np.cross(m3[:, 0], m3[:, 1])], axis=1)
            normal_m = -cof if det < 0 else cof
            for pi, prim in enumerate(mesh.get("primitives", [])):
                where = f"{src}: node '{nname}' primitive {pi}"
                attrs = prim.get("attributes", {})
                if "POSITION" not in attrs:
                    raise ConversionError(f"{where}: no POSITION")
                pos = _read_accessor(doc, buffers, attrs["POSITION"]).astype(np.float64)
                tris = _triangles_from_primitive(prim, doc, buffers, len(pos), where, warnings)
                if tris is None or len(tris) == 0:
                    continue
                wpos = pos @ m3.T + world[:3, 3]
                if det < 0:  # a mirroring transform reverses the winding: keep the front
                    tris = tris[:, [0, 2, 1]]
                wn = None
                if "NORMAL" in attrs:
                    nrm = _read_accessor(doc, buffers, attrs["NORMAL"]).astype(np.float64)
                    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
                    ok = np.isfinite(ln[:, 0]) & (ln[:, 0] > 0)
                    n1 = np.where(ok[:, None], nrm / np.where(ok[:, None], ln, 1.0), 0.0)
                    wn = n1 @ normal_m.T
                    ln2 = np.linalg.norm(wn, axis=1, keepdims=True)
                    ok &= np.isfinite(ln2[:, 0]) & (ln2[:, 0] > 0)
                    wn = np.where(ok[:, None], wn / np.where(ok[:, None], ln2, 1.0), 0.0)
                    bad = ~ok
                    if bad.any():
                        _warn(warnings, f"{where}: {int(bad.sum())} vertex normal(s) are NaN or "
                                        f"zero: the geometric normal is used there")
                        # un-index: every corner gets its own normal
                        flat = tris.reshape(-1)
                        p3 = wpos[flat].reshape(-1, 3, 3)
                        g = np.cross(p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0])
                        gl = np.linalg.norm(g, axis=1, keepdims=True)
                        g = np.where(gl > 0, g / np.where(gl > 0, gl, 1.0), [0.0, 0.0, 1.0])
                        cn = wn[flat].reshape(-1, 3, 3)
                        cb = bad[flat].reshape(-1, 3)
                        cn = np.where(cb[:, :, None], g[:, None, :], cn)
                        wpos = p3.reshape(-1, 3)
                        wn = cn.reshape(-1, 3)
                        tris = np.arange(len(wpos), dtype=np.int64).reshape(-1, 3)
                pending.append((f"{nname}_{pi}", ni, pi, wpos, wn, tris, prim.get("material"),
                                where))

    if not cameras:
        raise ConversionError(f"{src}: no camera node (glimpse refuses it too)")
    if len(cameras) > 1:
        _warn(warnings, f"{src}: {len(cameras)} cameras; using the first ('{cameras[0].name}')")

    # degenerate triangles: area below 1e-12 * diag^2 of all vertices (before skipping)
    if pending:
        allp = np.concatenate([p[3][p[5].reshape(-1)] for p in pending])
        scale2 = float(np.sum((allp.max(axis=0) - allp.min(axis=0)) ** 2))
    else:
        scale2 = 0.0
    min_area = 1e-12 * scale2 if math.isfinite(scale2) else 0.0
    meshes: list[MeshData] = []
    degenerate = 0
    for name, ni, pi, wpos, wn, tris, mi_, where in pending:
        e1 = wpos[tris[:, 1]] - wpos[tris[:, 0]]
        e2 = wpos[tris[:, 2]] - wpos[tris[:, 0]]
        fn = np.cross(e1, e2)
        area = 0.5 * np.linalg.norm(fn, axis=1)
        keep = (area > 0.0) & (area >= min_area)
        degenerate += int((~keep).sum())
        tris, fn = tris[keep], fn[keep]
        if len(tris) == 0:
            _warn(warnings, f"{where}: dropped: no triangle has a non-zero area")
            continue
        if wn is not None:
            # Mitsuba uses the *shading* normal for emitter sidedness (when a path hits the
            # emitter) and BSDF sides, glimpse the geometric one for emission: report
            # disagreements.
            avg = wn[tris].sum(axis=1)
            disagree = int((np.einsum("ij,ij->i", avg, fn) < 0).sum())
            if disagree:
                msg = (f"{where}: {disagree} of {len(tris)} triangles have vertex normals "
                       f"opposite to their CCW winding normal")
                if material(mi_).is_emitter:
                    # Mitsuba emits towards the shading normal, glimpse towards the CCW
                    # front: drop the normals so that both emit to the same side.
                    wn = None
                    msg += ": emitter, vertex normals dropped so Mitsuba emits to the CCW front"
                _warn(warnings, msg)
        meshes.append(MeshData(name=_sanitize(name), node=ni, primitive=pi, positions=wpos,
                               normals=wn, faces=tris.astype(np.uint32), material=material(mi_)))

    if not lights and not any(m.material.is_emitter for m in meshes):
        _warn(warnings, f"{src}: no lights (no emissive material and no point light): the image "
                        f"will be black")
    seen: dict[str, int] = {}
    for m in meshes:  # unique Mitsuba ids
        if m.name in seen:
            seen[m.name] += 1
            m.name = f"{m.name}_{seen[m.name]}"
        else:
            seen[m.name] = 0
    return GltfScene(path=path, meshes=meshes, point_lights=lights, camera=cameras[0],
                     default_resolution=default_res, warnings=warnings,
                     degenerate_triangles=degenerate)


# ----------------------------------------------------------------------------------------------
# Mitsuba dicts
# ----------------------------------------------------------------------------------------------


def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def bsdf_dict(m: MaterialSpec) -> dict:
    if m.kind == "diffuse":
        inner = {"type": "diffuse", "reflectance": _rgb(m.base_color)}
    elif m.kind == "mirror":
        inner = {"type": "conductor", "material": "none",
                 "specular_reflectance": _rgb(m.base_color)}
    elif m.kind == "glossy":
        inner = {"type": "roughconductor", "distribution": "ggx", "alpha": float(m.alpha),
                 "material": "none", "specular_reflectance": _rgb(m.base_color),
                 "sample_visible": True}
    elif m.kind == "glass":
        return {"type": "dielectric", "int_ior": float(m.ior), "ext_ior": 1.0}
    else:
        raise ConversionError(f"unknown material kind {m.kind}")
    return {"type": "twosided", "material": inner}


def emitter_dict(m: MaterialSpec) -> dict | None:
    if not m.is_emitter:
        return None
    return {"type": "area", "radiance": _rgb(m.emission)}


def _mi():
    import mitsuba as mi

    if mi.variant() is None:
        mi.set_variant(DEFAULT_VARIANT)
    return mi


def build_mesh(md: MeshData):
    """An in-memory ``mi.Mesh`` (world-space vertices, shading normals if the glTF has them)."""
    mi = _mi()
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf_dict(md.material))
    em = emitter_dict(md.material)
    if em is not None:
        props["emitter"] = mi.load_dict(em)
    mesh = mi.Mesh(md.name, len(md.positions), len(md.faces), props,
                   has_vertex_normals=md.normals is not None)
    params = mi.traverse(mesh)
    params["vertex_positions"] = md.positions.astype(np.float32).reshape(-1)
    if md.normals is not None:
        params["vertex_normals"] = md.normals.astype(np.float32).reshape(-1)
    params["faces"] = md.faces.astype(np.uint32).reshape(-1)
    params.update()
    return mesh


def camera_to_world(cam: CameraData):
    """glTF camera (looks down local -Z, +Y up) -> Mitsuba look_at transform.

    Mitsuba's look_at maps camera-local +X to up x dir (the *left* of the view) and its
    perspective projection mirrors sample x, so that image right = the glTF camera's +X.
    """
    mi = _mi()
    m = cam.world_from_camera
    origin = m[:3, 3]
    fwd = m[:3, :3] @ np.array([0.0, 0.0, -1.0])
    up = m[:3, :3] @ np.array([0.0, 1.0, 0.0])
    fwd = fwd / np.linalg.norm(fwd)
    up = up - fwd * np.dot(up, fwd)
    up = up / np.linalg.norm(up)
    return mi.ScalarTransform4f().look_at(
        origin=[float(x) for x in origin],
        target=[float(x) for x in origin + fwd],
        up=[float(x) for x in up],
    )


def resolve_resolution(gs: GltfScene, width: int | None, height: int | None) -> tuple[int, int]:
    if width is not None and height is not None:
        return int(width), int(height)
    if gs.default_resolution is not None:
        dw, dh = gs.default_resolution
    else:
        dh = 512
        dw = int(round(dh * gs.camera.aspect_ratio)) if gs.camera.aspect_ratio else 512
        gs.warnings.append(f"{os.path.basename(gs.path)}: no scenes[0].extras.width/height; "
                           f"using {dw}x{dh}")
    if width is not None:  # only one given: keep the scene's aspect
        return int(width), max(1, int(round(width * dh / dw)))
    if height is not None:
        return max(1, int(round(height * dw / dh))), int(height)
    return dw, dh


def scene_dict_from_parsed(gs: GltfScene, width=None, height=None, spp: int = 64,
                           max_depth: int = 8, seed: int = 0, rr_depth: int = 5,
                           mesh_mode: str = "python", ply_dir: str | None = None) -> dict:
    """Build the Mitsuba scene dict.

    mesh_mode 'python': shapes are in-memory ``mi.Mesh`` objects (for ``mi.load_dict``).
    mesh_mode 'ply': each mesh is written as binary PLY into ``ply_dir`` and referenced by a
    ``ply`` shape dict (serialisable to XML).
    """
    mi = _mi()
    w, h = resolve_resolution(gs, width, height)
    cam = gs.camera
    if cam.aspect_ratio and abs(cam.aspect_ratio - w / h) > 0.01 * (w / h):
        gs.warnings.append(f"{os.path.basename(gs.path)}: camera aspectRatio {cam.aspect_ratio:.4f}"
                           f" differs from the image's {w}/{h}; yfov is kept (fov_axis y)")
    lo, hi = gs.bounds
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    d: dict[str, Any] = {"type": "scene"}
    d["integrator"] = {"type": "path", "max_depth": int(max_depth), "rr_depth": int(rr_depth),
                       "hide_emitters": False}
    d["sensor"] = {
        "type": "perspective",
        "fov_axis": "y",
        "fov": math.degrees(cam.yfov),
        "near_clip": 1e-4 * diag,
        "far_clip": 1e3 * diag,
        "to_world": camera_to_world(cam),
        "sampler": {"type": "independent", "sample_count": int(spp), "seed": int(seed)},
        "film": {"type": "hdrfilm", "width": int(w), "height": int(h), "rfilter": {"type": "box"},
                 "pixel_format": "rgb", "component_format": "float32"},
    }
    for md in gs.meshes:
        if mesh_mode == "python":
            d[md.name] = build_mesh(md)
        elif mesh_mode == "ply":
            assert ply_dir is not None
            os.makedirs(ply_dir, exist_ok=True)
            fn = os.path.join(ply_dir, md.name + ".ply")
            build_mesh(md).write_ply(fn)
            shape = {"type": "ply", "filename": fn, "bsdf": bsdf_dict(md.material),
                     "face_normals": md.normals is None}
            em = emitter_dict(md.material)
            if em is not None:
                shape["emitter"] = em
            d[md.name] = shape
        else:
            raise ValueError(mesh_mode)
    for i, pl in enumerate(gs.point_lights):
        d[_sanitize(f"light_{i}_{pl.name}")] = {
            "type": "point",
            "position": mi.ScalarPoint3f(*[float(x) for x in pl.position]),
            "intensity": _rgb(pl.intensity),
        }
    return d


def load_scene_dict(path: str, width: int | None = None, height: int | None = None,
                    spp: int = 64, max_depth: int = 8, seed: int = 0, rr_depth: int = 5,
                    strict: bool = False, verbose: bool = True, mesh_mode: str = "python",
                    ply_dir: str | None = None) -> dict:
    """glTF file -> Mitsuba 3 scene dict (load it with ``mi.load_dict``).

    Resolution defaults to ``scenes[0].extras.width/height``. Warnings about anything outside
    the material contract go to stderr (``verbose``) or raise (``strict``).
    """
    gs = parse_gltf(path, strict=strict)
    d = scene_dict_from_parsed(gs, width, height, spp, max_depth, seed, rr_depth, mesh_mode,
                               ply_dir)
    if verbose:
        for wmsg in gs.warnings:
            print("warning:", wmsg, file=sys.stderr)
        if gs.degenerate_triangles:
            print(f"note: {gs.degenerate_triangles} degenerate triangles skipped", file=sys.stderr)
    return d


def describe(gs: GltfScene) -> str:
    lines = [f"{gs.path}: {len(gs.meshes)} meshes, "
             f"{sum(len(m.faces) for m in gs.meshes)} triangles, {len(gs.point_lights)} point "
             f"lights, camera '{gs.camera.name}' yfov {math.degrees(gs.camera.yfov):.3f} deg, "
             f"extras resolution {gs.default_resolution}"]
    for m in gs.meshes:
        mat = m.material
        extra = {"glossy": f" alpha={mat.alpha:g}", "glass": f" ior={mat.ior:g}"}.get(mat.kind, "")
        em = f" emission={tuple(round(c, 6) for c in mat.emission)}" if mat.is_emitter else ""
        lines.append(f"  {m.name}: {len(m.faces)} tris, normals={'yes' if m.normals is not None else 'no'}"
                     f", material '{mat.name}' -> {mat.kind} base={tuple(round(c, 6) for c in mat.base_color)}"
                     f"{extra}{em}")
    for pl in gs.point_lights:
        lines.append(f"  point '{pl.name}' at {tuple(round(float(c), 6) for c in pl.position)} "
                     f"I={pl.intensity} W/sr")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# XML writer (Mitsuba 3.x no longer ships dict_to_xml)
# ----------------------------------------------------------------------------------------------

_TAGS = {
    "twosided": "bsdf", "diffuse": "bsdf", "conductor": "bsdf", "roughconductor": "bsdf",
    "dielectric": "bsdf", "area": "emitter", "point": "emitter", "ply": "shape",
    "perspective": "sensor", "hdrfilm": "film", "box": "rfilter", "independent": "sampler",
    "path": "integrator",
}


def _fmt(x: float) -> str:
    return repr(float(x))


def _xml_value(name: str, v, ind: str, mi) -> list[str]:
    from xml.sax.saxutils import quoteattr

    if isinstance(v, dict):
        if v.get("type") == "rgb":
            return [f'{ind}<rgb name="{name}" value="{", ".join(_fmt(c) for c in v["value"])}"/>']
        return _xml_plugin(v, ind, mi, name)
    if isinstance(v, bool):
        return [f'{ind}<boolean name="{name}" value="{str(v).lower()}"/>']
    if isinstance(v, int):
        return [f'{ind}<integer name="{name}" value="{v}"/>']
    if isinstance(v, float):
        return [f'{ind}<float name="{name}" value="{_fmt(v)}"/>']
    if isinstance(v, str):
        return [f"{ind}<string name=\"{name}\" value={quoteattr(v)}/>"]
    if isinstance(v, mi.ScalarTransform4f):
        mat = np.array(v.matrix).reshape(4, 4)
        vals = " ".join(_fmt(c) for c in mat.reshape(-1))
        return [f'{ind}<transform name="{name}">', f'{ind}    <matrix value="{vals}"/>',
                f"{ind}</transform>"]
    if isinstance(v, mi.ScalarPoint3f):
        return [f'{ind}<point name="{name}" x="{_fmt(v[0])}" y="{_fmt(v[1])}" z="{_fmt(v[2])}"/>']
    raise TypeError(f"cannot write {name}={v!r} as XML")


def _xml_plugin(d: dict, ind: str, mi, name: str | None = None) -> list[str]:
    t = d["type"]
    tag = _TAGS[t]
    out = [f'{ind}<{tag} type="{t}">']  # nested plugins need no name
    for k, v in d.items():
        if k == "type":
            continue
        out += _xml_value(k, v, ind + "    ", mi)
    out.append(f"{ind}</{tag}>")
    return out


def dict_to_xml(d: dict) -> str:
    mi = _mi()
    out = ['<?xml version="1.0" encoding="utf-8"?>', '<scene version="3.0.0">']
    for k, v in d.items():
        if k == "type":
            continue
        if not isinstance(v, dict):
            raise TypeError(f"{k}: XML export needs mesh_mode='ply'")
        lines = _xml_plugin(v, "    ", mi)
        out += [f"    <!-- {k} -->"] + lines
    out.append("</scene>")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", help="glimpse glTF 2.0 scene (.gltf/.glb)")
    ap.add_argument("-o", "--output", help="XML file to write (PLY meshes go to <stem>_meshes/)")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--rr-depth", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", help="WxH (default: scenes[0].extras.width/height)")
    ap.add_argument("--strict", action="store_true", help="error on anything outside the contract")
    ap.add_argument("--check", action="store_true",
                    help="also build the in-memory scene with mi.load_dict and the XML with "
                         "mi.load_file")
    args = ap.parse_args(argv)
    mi = _mi()
    w = h = None
    if args.resolution:
        w, h = (int(x) for x in args.resolution.lower().split("x"))
    gs = parse_gltf(args.scene, strict=args.strict)
    print(describe(gs))
    if args.output:
        stem = os.path.splitext(os.path.abspath(args.output))[0]
        d = scene_dict_from_parsed(gs, w, h, args.spp, args.max_depth, args.seed, args.rr_depth,
                                   mesh_mode="ply", ply_dir=stem + "_meshes")
        xml_dir = os.path.dirname(os.path.abspath(args.output))
        os.makedirs(xml_dir, exist_ok=True)
        for v in d.values():  # PLY paths relative to the XML (Mitsuba resolves them there)
            if isinstance(v, dict) and v.get("type") == "ply":
                v["filename"] = os.path.relpath(v["filename"], xml_dir)
        head = ("<!-- Generated by benches/mitsuba/gltf_to_mitsuba.py from "
                + os.path.abspath(args.scene).replace("--", "- -") + "\n"
                + "\n".join("     " + ln.replace("--", "- -") for ln in describe(gs).splitlines())
                + " -->\n")
        xml = dict_to_xml(d)
        first_nl = xml.index("\n") + 1
        with open(args.output, "w") as f:
            f.write(xml[:first_nl] + head + xml[first_nl:])
        print(f"wrote {args.output}")
        if args.check:
            cwd = os.getcwd()
            os.chdir("/")  # prove the relative PLY paths resolve against the XML's folder
            try:
                mi.load_file(os.path.abspath(os.path.join(cwd, args.output)))
            finally:
                os.chdir(cwd)
            print("  mi.load_file: ok")
    if args.check:
        d2 = scene_dict_from_parsed(gs, w, h, args.spp, args.max_depth, args.seed, args.rr_depth)
        sc = mi.load_dict(d2)
        print(f"  mi.load_dict: ok ({len(sc.shapes())} shapes, {len(sc.emitters())} emitters)")
    for wmsg in gs.warnings:
        print("warning:", wmsg, file=sys.stderr)
    if gs.degenerate_triangles:
        print(f"note: {gs.degenerate_triangles} degenerate triangles skipped", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
