"""Offscreen rendering of coloured and textured triangle meshes (moderngl, EGL; Mesa llvmpipe on CPUs).

Conventions
-----------
* World: any right-handed frame (animacy's is y up, metres).
* Camera coordinates (the tracking schema's): x right, y down, z forward. A
  :class:`Camera` holds the world→camera rotation ``R`` and translation ``t``
  (``p_cam = R p_world + t``) and pinhole intrinsics ``fx, fy, cx, cy``.
* Pixels: ``(u, v)`` with the origin at the top-left *corner* of the image, so pixel
  ``(i, j)`` covers ``[i, i+1) × [j, j+1)`` and its centre is ``(i + 0.5, j + 0.5)``;
  a normalised coordinate times the width (MediaPipe's landmarks) is in the same
  convention. ``cx = width / 2`` centres the principal point.
* OpenGL's camera space is ``(x, −y, −z)`` of the schema's, and its read-back is
  bottom-up; both are handled here, so images come out top-down.

Shading is Lambert with a key and a fill light plus ambient, 4× MSAA by default. A mesh's
colours may be multiplied by textures (:class:`Texturing`): all of them packed into one
atlas image (:func:`pack_atlas`), each vertex sampling its own rectangle of it, repeating.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from animacy.errors import InputError
from animacy.io.mesh import vertex_normals

#: A renderable mesh: ``(vertices (N, 3), faces (T, 3), colors (N, 3) or (3,))``, colours
#: in [0, 1]; optionally a fourth item ``normals (N, 3)`` (None or absent: smooth normals
#: are computed) and a fifth, a :class:`Texturing` of its vertices.
MeshLike = tuple


@dataclass
class Texturing:
    """Texture mapping of one mesh's vertices onto an atlas image.

    Parameters
    ----------
    atlas : (H, W, 3) uint8
        The textures side by side (:func:`pack_atlas`), top row first.
    uv : (N, 2) float
        Each vertex's coordinates in its own texture, as glTF has them: origin at the
        image's top-left corner, repeating outside [0, 1].
    rect : (N, 4) float
        The rectangle ``(u0, v0, du, dv)`` of the atlas (fractions of its width and height,
        from its top-left corner) that holds each vertex's texture; ``du = 0``: the vertex
        has no texture, its colour alone is drawn.
    """

    atlas: np.ndarray
    uv: np.ndarray
    rect: np.ndarray


def pack_atlas(images: list[np.ndarray], tile: int = 512, pad: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Pack images into one atlas, in rows (largest first).

    Parameters
    ----------
    images : list of (h, w, 3) uint8
    tile : int, default 512
        Longest side an image keeps (larger ones are downscaled: a preview panel of a few
        hundred pixels shows no more, and 19 textures of 2048² would not fit a texture).
    pad : int, default 2
        Pixels of each image's edge repeated around it, so that filtering at its border
        does not blend in a neighbour.

    Returns
    -------
    atlas : (H, W, 3) uint8
    rects : (len(images), 4) float
        Each image's ``(u0, v0, du, dv)`` in the atlas (:class:`Texturing`).
    """
    from PIL import Image

    scaled = []
    for image in images:
        h, w = image.shape[:2]
        factor = min(1.0, tile / max(h, w))
        if factor < 1.0:
            image = np.asarray(Image.fromarray(image).resize((max(1, round(w * factor)), max(1, round(h * factor))),
                                                             Image.LANCZOS))
        scaled.append(np.pad(image, ((pad, pad), (pad, pad), (0, 0)), mode="edge"))
    order = sorted(range(len(scaled)), key=lambda k: -scaled[k].shape[0])
    width = max([s.shape[1] for s in scaled] + [int(np.ceil(np.sqrt(sum(s.shape[0] * s.shape[1] for s in scaled))))])
    places, x, y, row = {}, 0, 0, 0
    for k in order:
        h, w = scaled[k].shape[:2]
        if x + w > width:
            x, y, row = 0, y + row, 0
        places[k] = (x, y)
        x, row = x + w, max(row, h)
    atlas = np.zeros((max(y + row, 1), max(width, 1), 3), dtype=np.uint8)
    rects = np.zeros((len(scaled), 4))
    for k, (x, y) in places.items():
        h, w = scaled[k].shape[:2]
        atlas[y:y + h, x:x + w] = scaled[k]
        rects[k] = [(x + pad) / atlas.shape[1], (y + pad) / atlas.shape[0], (w - 2 * pad) / atlas.shape[1],
                    (h - 2 * pad) / atlas.shape[0]]
    return atlas, rects


@dataclass
class Camera:
    """A pinhole camera in the schema's convention (x right, y down, z forward).

    Parameters
    ----------
    fx, fy, cx, cy : float
        Intrinsics in pixels (see the module docstring for the pixel convention).
    width, height : int
        Image size in pixels.
    R : (3, 3) float
        World→camera rotation.
    t : (3,) float
        World→camera translation: ``p_cam = R @ p_world + t``.
    near, far : float, default 0.1, 100
        Clipping distances along z (metres).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    near: float = 0.1
    far: float = 100.0

    def __post_init__(self) -> None:
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(3)
        self.width, self.height = int(self.width), int(self.height)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def look_at(
        cls,
        eye: np.ndarray,
        target: np.ndarray,
        width: int,
        height: int,
        fov_y: float = 50.0,
        up: np.ndarray = (0.0, 1.0, 0.0),
        near: float = 0.1,
        far: float = 100.0,
    ) -> "Camera":
        """A camera at ``eye`` looking at ``target`` with vertical field of view ``fov_y``
        degrees, square pixels and a centred principal point; ``up`` is the world
        direction that appears upwards in the image."""
        eye = np.asarray(eye, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - eye
        if np.linalg.norm(forward) < 1e-12:
            raise InputError("camera", "eye and target coincide")
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(up, dtype=np.float64))
        if np.linalg.norm(right) < 1e-9:
            raise InputError("camera", "the viewing direction is parallel to the up vector")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        f = 0.5 * height / np.tan(np.radians(fov_y) / 2.0)
        return cls(f, f, width / 2.0, height / 2.0, width, height, R, -R @ eye, near, far)

    @classmethod
    def from_dict(cls, data: dict) -> "Camera":
        """Inverse of :meth:`to_dict`."""
        return cls(data["fx"], data["fy"], data["cx"], data["cy"], data["width"], data["height"],
                   np.asarray(data["R"]), np.asarray(data["t"]), data.get("near", 0.1), data.get("far", 100.0))

    # ------------------------------------------------------------------ geometry
    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix ``(3, 3)``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def position(self) -> np.ndarray:
        """Camera centre in world coordinates ``(3,)``."""
        return -self.R.T @ self.t

    @property
    def fov_y(self) -> float:
        """Vertical field of view in degrees."""
        return float(np.degrees(2.0 * np.arctan(0.5 * self.height / self.fy)))

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` → camera coordinates ``(..., 3)``."""
        return np.asarray(points_world, dtype=np.float64) @ self.R.T + self.t

    def project_camera(self, points_camera: np.ndarray) -> np.ndarray:
        """Camera-coordinate points ``(..., 3)`` → pixels ``(..., 2)`` (NaN behind the camera)."""
        p = np.asarray(points_camera, dtype=np.float64)
        z = np.where(p[..., 2] > 1e-9, p[..., 2], np.nan)
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], axis=-1)

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` → pixels ``(..., 2)`` (NaN behind the camera)."""
        return self.project_camera(self.to_camera(points_world))

    def gl_view_projection(self) -> np.ndarray:
        """The 4×4 OpenGL clip-from-world matrix (row-major) equivalent to :meth:`project`."""
        w, h, n, f = self.width, self.height, self.near, self.far
        # Clip coordinates straight from schema camera coordinates (w_clip = z):
        # ndc_x = 2u/W − 1, ndc_y = 1 − 2v/H (the image's top row is GL's top).
        proj = np.array([
            [2 * self.fx / w, 0.0, 2 * self.cx / w - 1.0, 0.0],
            [0.0, -2 * self.fy / h, 1.0 - 2 * self.cy / h, 0.0],
            [0.0, 0.0, (f + n) / (f - n), -2 * f * n / (f - n)],
            [0.0, 0.0, 1.0, 0.0],
        ])
        view = np.eye(4)
        view[:3, :3], view[:3, 3] = self.R, self.t
        return proj @ view

    def to_dict(self) -> dict:
        """JSON-ready intrinsics and extrinsics."""
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height,
                "R": np.round(self.R, 9).tolist(), "t": np.round(self.t, 9).tolist(),
                "near": self.near, "far": self.far,
                "convention": "p_cam = R p_world + t; camera x right, y down, z forward; "
                              "pixel origin at the image's top-left corner"}


# The mesh shaders, compiled twice: as they are, and with TEXTURED defined (the colour
# multiplied by the texel; a repeating texture coordinate wraps inside its own rectangle
# of the atlas). ``#version`` must come first: the define goes after it (_with_textures).
_VERTEX = """
#version 330
uniform mat4 clip_from_world;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
out vec3 v_normal;
out vec3 v_color;
#ifdef TEXTURED
in vec2 in_uv;
in vec4 in_rect;
out vec2 v_uv;
flat out vec4 v_rect;
#endif
void main() {
    gl_Position = clip_from_world * vec4(in_position, 1.0);
    v_normal = in_normal;
    v_color = in_color;
#ifdef TEXTURED
    v_uv = in_uv;
    v_rect = in_rect;
#endif
}
"""

_FRAGMENT = """
#version 330
uniform vec3 key_direction;   // world direction towards the key light
uniform vec3 fill_direction;
uniform vec3 light_levels;    // key, fill, ambient
in vec3 v_normal;
in vec3 v_color;
out vec4 out_color;
#ifdef TEXTURED
uniform sampler2D atlas;
in vec2 v_uv;
flat in vec4 v_rect;
#endif
void main() {
    vec3 color = v_color;
#ifdef TEXTURED
    if (v_rect.z > 0.0) color *= texture(atlas, v_rect.xy + fract(v_uv) * v_rect.zw).rgb;
#endif
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    float light = light_levels.x * max(dot(n, key_direction), 0.0)
                + light_levels.y * max(dot(n, fill_direction), 0.0)
                + light_levels.z;
    out_color = vec4(clamp(color * light, 0.0, 1.0), 1.0);
}
"""


def _with_textures(source: str) -> str:
    return source.replace("#version 330\n", "#version 330\n#define TEXTURED\n", 1)


_BACKGROUND_VERTEX = """
#version 330
in vec2 in_corner;
out vec2 v_uv;
void main() {
    gl_Position = vec4(in_corner, 0.0, 1.0);
    v_uv = 0.5 * (in_corner + 1.0);
}
"""

_BACKGROUND_FRAGMENT = """
#version 330
uniform sampler2D image;
in vec2 v_uv;
out vec4 out_color;
void main() { out_color = texture(image, v_uv); }
"""


@dataclass
class Lighting:
    """Lambert lighting: directions point from the scene towards the lights (world frame).

    Parameters
    ----------
    key_direction, fill_direction : (3,) float
        Unit-normalised on use.
    key, fill, ambient : float
        Intensities; a surface facing the key light gets ``key + ambient``.
    """

    key_direction: np.ndarray = field(default_factory=lambda: np.array([0.4, 0.8, 0.6]))
    fill_direction: np.ndarray = field(default_factory=lambda: np.array([-0.6, 0.3, -0.4]))
    key: float = 0.75
    fill: float = 0.3
    ambient: float = 0.25


class Renderer:
    """Offscreen OpenGL renderer of coloured triangle meshes.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    msaa : int, default 4
        Multisample count (0 or 1 for none).

    Examples
    --------
    >>> r = Renderer(320, 240)
    >>> cam = Camera.look_at([0, 1, 3], [0, 1, 0], 320, 240)
    >>> rgb = r.render([(verts, faces, (0.8, 0.2, 0.2))], cam, background=(1, 1, 1))
    """

    def __init__(self, width: int, height: int, msaa: int = 4):
        import moderngl

        if width < 1 or height < 1:
            raise InputError("size", f"must be positive, got {width}x{height}")
        self.width, self.height = int(width), int(height)
        try:
            self.ctx = moderngl.create_standalone_context(backend="egl")
        except Exception as err:  # no EGL driver: say so in one line
            raise InputError("renderer", f"cannot create an offscreen OpenGL context ({err})") from None
        size = (self.width, self.height)
        samples = msaa if msaa and msaa > 1 else 0
        self._ms = self.ctx.framebuffer([self.ctx.renderbuffer(size, 4, samples=samples)],
                                        self.ctx.depth_renderbuffer(size, samples=samples))
        # Resolving blits colour and depth (one sample's depth per pixel).
        self._resolved = self.ctx.framebuffer([self.ctx.renderbuffer(size, 4)], self.ctx.depth_renderbuffer(size)) \
            if samples else self._ms
        self._program = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self._bg_program = self.ctx.program(vertex_shader=_BACKGROUND_VERTEX, fragment_shader=_BACKGROUND_FRAGMENT)
        corners = np.array([-1, -1, 1, -1, -1, 1, 1, 1], dtype=np.float32)
        self._bg_vao = self.ctx.vertex_array(self._bg_program, [(self.ctx.buffer(corners.tobytes()), "2f", "in_corner")])
        self._bg_texture = self.ctx.texture(size, 3)
        self._bg_source: np.ndarray | None = None
        self._vbo = self._ibo = None
        self._vaos: dict[bool, object] = {}  # textured or not -> vertex array on the buffers
        self._textured_program = self._atlas = self._atlas_source = None

    def _upload(self, meshes: list[MeshLike]) -> tuple[int, bool]:
        """Pack the meshes into one interleaved vertex buffer; returns the index count and
        whether it carries texture coordinates (when any mesh has a :class:`Texturing`)."""
        if any(len(mesh) not in (3, 4, 5) for mesh in meshes):
            raise InputError("mesh", "expected (vertices, faces, colors[, normals[, texturing]])")
        texturings = [mesh[4] for mesh in meshes if len(mesh) == 5 and mesh[4] is not None]
        if len({id(t.atlas) for t in texturings}) > 1:
            raise InputError("mesh", "textured meshes drawn together must share one atlas")
        textured = bool(texturings)
        chunks, indices, base = [], [], 0
        for mesh in meshes:
            v = np.asarray(mesh[0], dtype=np.float32).reshape(-1, 3)
            f = np.asarray(mesh[1], dtype=np.int64).reshape(-1, 3)
            normals = mesh[3] if len(mesh) > 3 else None
            # Interleaved position, normal, colour (and uv, rect): filled in place (no stacked float64 copy).
            chunk = np.empty((len(v), 15 if textured else 9), dtype=np.float32)
            chunk[:, :3] = v
            chunk[:, 3:6] = vertex_normals(v, f) if normals is None else np.asarray(normals, dtype=np.float32).reshape(-1, 3)
            chunk[:, 6:9] = np.asarray(mesh[2], dtype=np.float32)
            if len(mesh) == 5 and mesh[4] is not None:
                chunk[:, 9:11], chunk[:, 11:] = mesh[4].uv, mesh[4].rect
            elif textured:  # drawn beside a textured mesh: no texture of its own (du = 0)
                chunk[:, 9:] = 0.0
            chunks.append(chunk)
            indices.append((f + base).astype(np.uint32))
            base += len(v)
        if not chunks:
            return 0, False
        data = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
        index = indices[0] if len(indices) == 1 else np.concatenate(indices)
        if self._vbo is None or data.nbytes > self._vbo.size or index.nbytes > self._ibo.size:
            for obj in (*self._vaos.values(), self._vbo, self._ibo):
                if obj is not None:
                    obj.release()
            self._vaos = {}
            self._vbo = self.ctx.buffer(reserve=max(data.nbytes, 1 << 16) * 2, dynamic=True)
            self._ibo = self.ctx.buffer(reserve=max(index.nbytes, 1 << 16) * 2, dynamic=True)
        if textured not in self._vaos:
            if textured and self._textured_program is None:
                self._textured_program = self.ctx.program(vertex_shader=_with_textures(_VERTEX),
                                                          fragment_shader=_with_textures(_FRAGMENT))
            layout = ("3f 3f 3f 2f 4f", "in_position", "in_normal", "in_color", "in_uv", "in_rect") if textured \
                else ("3f 3f 3f", "in_position", "in_normal", "in_color")
            program = self._textured_program if textured else self._program
            self._vaos[textured] = self.ctx.vertex_array(program, [(self._vbo, *layout)], index_buffer=self._ibo,
                                                         index_element_size=4)
        if textured and self._atlas_source is not texturings[0].atlas:  # upload once per atlas object
            atlas = np.ascontiguousarray(texturings[0].atlas, dtype=np.uint8)
            if self._atlas is not None:
                self._atlas.release()
            self._atlas = self.ctx.texture((atlas.shape[1], atlas.shape[0]), 3, atlas.tobytes(), alignment=1)
            self._atlas.repeat_x = self._atlas.repeat_y = False
            self._atlas_source = texturings[0].atlas
        self._vbo.write(data)
        self._ibo.write(index)
        return sum(len(i) for i in indices) * 3, textured

    def _draw_background(self, background) -> None:
        import moderngl

        bg = np.asarray(background)
        if bg.ndim == 1:
            r, g, b = (float(x) for x in bg[:3])
            self._ms.clear(r, g, b, 1.0, depth=1.0)
            return
        if bg.shape != (self.height, self.width, 3):
            raise InputError("background", f"image has shape {bg.shape}, expected ({self.height}, {self.width}, 3)")
        self._ms.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        if self._bg_source is not background:  # upload once per image object
            self._bg_texture.write(np.ascontiguousarray(bg[::-1], dtype=np.uint8).tobytes())
            self._bg_source = background
        self._bg_texture.use(0)
        self._bg_vao.render(moderngl.TRIANGLE_STRIP)

    def render(
        self,
        meshes: list[MeshLike],
        camera: Camera,
        background: tuple | np.ndarray = (1.0, 1.0, 1.0),
        lighting: Lighting | None = None,
        return_depth: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Render meshes over a background.

        Parameters
        ----------
        meshes : list of (vertices (N, 3), faces (T, 3), colors (N, 3) or (3,)[, normals (N, 3)[, texturing]])
            World-space meshes, colours in [0, 1], optionally multiplied by textures
            (:class:`Texturing`; the meshes drawn together share one atlas).
        camera : Camera
            Must have the renderer's size.
        background : (3,) float in [0, 1] or (H, W, 3) uint8
            A plain colour or an image of the renderer's size (uploaded once while the
            same array object is passed).
        lighting : Lighting, optional
            Defaults to :class:`Lighting` ().
        return_depth : bool, default False
            Also return the depth layer.

        Returns
        -------
        rgb : (H, W, 3) uint8
            Top-down image.
        depth : (H, W) float32, only with ``return_depth``
            Camera-space z (metres) of the nearest surface, ``inf`` where no mesh is.
        """
        import moderngl as mgl

        if (camera.width, camera.height) != (self.width, self.height):
            raise InputError("camera", f"is {camera.width}x{camera.height} but the renderer is {self.width}x{self.height}")
        lighting = lighting or Lighting()
        count, textured = self._upload(meshes)
        self._ms.use()
        self.ctx.disable(mgl.DEPTH_TEST)
        self._draw_background(background)
        self.ctx.enable(mgl.DEPTH_TEST)
        if count:
            prog = self._textured_program if textured else self._program
            if textured:
                self._atlas.use(1)
                prog["atlas"].value = 1
            prog["clip_from_world"].write(camera.gl_view_projection().T.astype(np.float32).tobytes())
            prog["key_direction"].value = tuple(lighting.key_direction / np.linalg.norm(lighting.key_direction))
            prog["fill_direction"].value = tuple(lighting.fill_direction / np.linalg.norm(lighting.fill_direction))
            prog["light_levels"].value = (lighting.key, lighting.fill, lighting.ambient)
            self._vaos[textured].render(mgl.TRIANGLES, vertices=count)
        if self._resolved is not self._ms:
            self.ctx.copy_framebuffer(self._resolved, self._ms)
        h, w = self.height, self.width
        rgb = np.frombuffer(self._resolved.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
        if not return_depth:
            return rgb
        window = np.frombuffer(self._resolved.read(components=1, attachment=-1, dtype="f4"), np.float32).reshape(h, w)[::-1]
        n, f = camera.near, camera.far
        ndc = 2.0 * window.astype(np.float64) - 1.0
        depth = np.where(window < 1.0, 2.0 * f * n / ((f + n) - ndc * (f - n)), np.inf).astype(np.float32)
        return rgb, depth

    def release(self) -> None:
        """Free the GL context."""
        self.ctx.release()

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
