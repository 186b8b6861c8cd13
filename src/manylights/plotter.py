"""A pyvista Plotter as a manylights scene: its meshes, materials, camera and lights.

:func:`scene_from_plotter` (also ``ml.Scene.from_plotter``) reads what the plotter would
draw and maps it onto manylights' records, refusing what has no equivalent rather than
rendering something else:

* **Meshes**: every visible 3-D actor with a dataset, placed by the actor's full matrix
  (``user_matrix`` after ``scale``/``orientation``/``position``/``origin``, as VTK does).
  ``interpolation="flat"`` (pyvista's default) gives flat normals, Gouraud/Phong smooth
  ones (the mesh's own, else computed and split at ``feature_angle``). Refused: colouring
  by scalars, textures, opacity < 1, wireframe/points styles, PBR. Edges
  (``show_edges``) are not drawn. 2-D actors (text, scalar bars) are skipped and listed.
* **Materials**, one per actor, in actor order: ``Ca = ambient · ambient_color``,
  ``Cd = diffuse · diffuse_color``, ``Cs = specular · specular_color``,
  ``s = specular_power``. An actor with ``lighting=False`` (unlit in VTK: ambient plus
  diffuse colour) becomes ``Ca = ambient · ambient_color + diffuse · diffuse_color``.
* **Camera**: position, focal point, view up, view angle (a horizontal one converted to
  vertical) and ``window_size``; parallel projection is refused. A plotter that has not
  been shown yet gets the camera pyvista would give it on its first render.
* **Lights**: every switched-on light. Headlights sit at the camera, camera lights are
  moved by the camera's light transform, scene lights are where they are (with their
  own ``transform_matrix``). ``positional=False`` → directional (``w = 0``, xyz from the
  focal point towards the light); positional → point lights. VTK's attenuation
  ``1 / (a + b·d + c·d²)`` maps where it can: ``(a, 0, 0)`` → ``"none"`` with intensity
  ``I / a``, ``(0, 0, c)`` → ``"inverse_square"`` with intensity ``I / c``; other values,
  positional lights that need different modes, spotlights (``cone_angle < 90``) and
  lights whose diffuse and specular colours differ are refused.
* ``shade_kwargs``: what makes :func:`manylights.shade` light it as VTK does:
  ``ambient_light=(1, 1, 1)`` (VTK adds the ambient term unscaled by any light),
  ``specular="phong"`` (VTK's ``R·V`` lobe) and the renderer's ``background``. VTK's
  two-sided lighting (back faces lit as if flipped) has no equivalent: back faces are
  shaded with the normals they have.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .records import Lights, Materials

#: vtkProperty representation and interpolation codes.
_SURFACE, _FLAT, _PBR = 2, 0, 3


@dataclass(frozen=True)
class PlotterScene:
    """What :func:`scene_from_plotter` returns; unpacks as ``scene, camera, materials, lights``.

    Attributes
    ----------
    scene : Scene
    camera : Camera
    materials : Materials
        One per mesh, in actor order (``scene.materials`` are their ids).
    lights : Lights
        The plotter's own lights (possibly none).
    shade_kwargs : dict
        ``ambient_light``, ``specular`` and ``background`` that light it as VTK does.
    skipped : tuple of str
        Actors left out: 2-D ones, hidden ones, ones without a dataset.
    """

    scene: object
    camera: Camera
    materials: Materials
    lights: Lights
    shade_kwargs: dict = field(default_factory=dict)
    skipped: tuple[str, ...] = ()

    def __iter__(self):
        return iter((self.scene, self.camera, self.materials, self.lights))


def _matrix(vtk_matrix) -> np.ndarray:
    return np.array([[vtk_matrix.GetElement(i, j) for j in range(4)] for i in range(4)])


def _mapper_input(mapper):
    """What the mapper draws: its input, brought up to date if a pipeline produces it."""
    if mapper.GetNumberOfInputConnections(0) == 0:
        return None
    producer = mapper.GetInputAlgorithm()
    if producer is not None:
        producer.Update()
    return mapper.GetInputDataObject(0, 0)


def _check_actor(name: str, actor, mesh) -> None:
    prop = actor.GetProperty()
    if prop.GetRepresentation() != _SURFACE:
        style = {0: "points", 1: "wireframe"}.get(prop.GetRepresentation(), "?")
        raise ValueError(f"actor {name!r} is drawn as {style}; only surfaces can be shaded")
    if prop.GetInterpolation() == _PBR:
        raise ValueError(f"actor {name!r} uses PBR; its metallic/roughness has no equivalent")
    if prop.GetOpacity() < 1:
        raise ValueError(
            f"actor {name!r} has opacity {prop.GetOpacity()}; manylights renders opaque surfaces"
        )
    if actor.GetTexture() is not None or prop.GetNumberOfTextures() > 0:
        raise ValueError(f"actor {name!r} is textured; materials are one colour per mesh")
    mapper = actor.GetMapper()
    if mapper.GetScalarVisibility() and (
        mesh.point_data.active_scalars_name or mesh.cell_data.active_scalars_name
    ):
        scalars = mesh.point_data.active_scalars_name or mesh.cell_data.active_scalars_name
        raise ValueError(
            f"actor {name!r} is coloured by scalars {scalars!r}; materials are one colour "
            "per mesh: add it with color=... (or set actor.mapper.scalar_visibility = False)"
        )


def _material(actor) -> tuple[list[float], list[float], list[float], float]:
    p = actor.GetProperty()
    ambient = [p.GetAmbient() * c for c in p.GetAmbientColor()]
    diffuse = [p.GetDiffuse() * c for c in p.GetDiffuseColor()]
    specular = [p.GetSpecular() * c for c in p.GetSpecularColor()]
    if not p.GetLighting():
        return [a + d for a, d in zip(ambient, diffuse, strict=True)], [0.0] * 3, [0.0] * 3, 1.0
    return ambient, diffuse, specular, float(p.GetSpecularPower())


def _camera(plotter) -> Camera:
    if not getattr(plotter, "camera_set", True):
        # What pyvista's first render does to a camera nobody placed.
        plotter.camera_position = plotter.get_default_cam_pos()
        plotter.reset_camera()
        plotter.camera_set = True
    cam = plotter.renderer.GetActiveCamera()
    if cam.GetParallelProjection():
        raise ValueError("the plotter's camera uses parallel projection; only perspective maps")
    w, h = (int(v) for v in plotter.window_size)
    angle = cam.GetViewAngle()
    if cam.GetUseHorizontalViewAngle():
        angle = math.degrees(2 * math.atan(math.tan(math.radians(angle) / 2) * h / w))
    return Camera(cam.GetPosition(), cam.GetFocalPoint(), cam.GetViewUp(), angle, (w, h))


def _light_rows(plotter) -> tuple[list, list, list, list]:
    """Per switched-on light: (x, y, z, w), colour, intensity, attenuation mode or None."""
    cam = plotter.renderer.GetActiveCamera()
    to_world = _matrix(cam.GetCameraLightTransformMatrix())
    rows: tuple[list, list, list, list] = ([], [], [], [])
    for k, light in enumerate(plotter.renderer.lights):
        if not light.GetSwitch():
            continue
        if light.GetLightType() == 1:  # headlight
            pos, focal = np.array(cam.GetPosition()), np.array(cam.GetFocalPoint())
        elif light.GetLightType() == 2:  # camera light
            pos = (to_world @ [*light.GetPosition(), 1.0])[:3]
            focal = (to_world @ [*light.GetFocalPoint(), 1.0])[:3]
        else:
            pos = np.array(light.GetTransformedPosition())
            focal = np.array(light.GetTransformedFocalPoint())
        if not np.allclose(light.GetDiffuseColor(), light.GetSpecularColor()):
            raise ValueError(
                f"light {k} has diffuse colour {light.GetDiffuseColor()} and specular colour "
                f"{light.GetSpecularColor()}; manylights lights have one colour"
            )
        intensity, mode = float(light.GetIntensity()), None
        if light.GetPositional():
            if light.GetConeAngle() < 90:
                raise ValueError(
                    f"light {k} is a spotlight (cone_angle {light.GetConeAngle()} < 90); "
                    "manylights has point and directional lights only"
                )
            a, b, c = light.GetAttenuationValues()
            if b == 0 and c == 0 and a > 0:
                mode, intensity = "none", intensity / a
            elif a == 0 and b == 0 and c > 0:
                mode, intensity = "inverse_square", intensity / c
            else:
                raise ValueError(
                    f"light {k} has attenuation_values {(a, b, c)}; only (a, 0, 0) (none) "
                    "and (0, 0, c) (inverse square) have a manylights equivalent"
                )
            xyzw = [*pos, 1.0]
        else:
            d = pos - focal
            if not np.any(d):
                raise ValueError(f"light {k} is directional with position == focal_point")
            xyzw = [*d, 0.0]
        values = (xyzw, list(light.GetDiffuseColor()), intensity, mode)
        for row, value in zip(rows, values, strict=True):
            row.append(value)
    return rows


def _lights(plotter) -> Lights:
    position, color, intensity, modes = _light_rows(plotter)
    used = sorted({m for m in modes if m is not None})
    if len(used) > 1:
        raise ValueError(
            f"the plotter's positional lights use attenuations {used}; one Lights set has "
            "one attenuation mode"
        )
    attenuation = used[0] if used else "none"
    return Lights(
        np.reshape(position, (-1, 4)),
        np.reshape(color, (-1, 3)),
        np.asarray(intensity, np.float64),
        attenuation=attenuation,
    )


def scene_from_plotter(plotter, *, scene_type, feature_angle=30.0) -> PlotterScene:
    """A pyvista Plotter's meshes, materials, camera and lights (see the module docstring).

    Parameters
    ----------
    plotter : pyvista.Plotter
        Its active renderer is used.
    scene_type : type
        The :class:`~manylights.scene.Scene` class (``Scene.from_plotter`` passes itself).
    feature_angle : float or None, default 30
        For smooth actors whose meshes have no normals.

    Returns
    -------
    PlotterScene
        ``scene, camera, materials, lights`` (it unpacks as these four), plus
        ``shade_kwargs`` and the names of ``skipped`` 2-D or empty actors.

    Raises
    ------
    TypeError
        ``plotter`` is not a pyvista Plotter.
    ValueError
        Nothing to shade, or an actor, camera or light with no equivalent (the message
        names it and says what would map).

    Examples
    --------
    >>> import pyvista as pv, manylights as ml
    >>> pl = pv.Plotter(off_screen=True, window_size=(320, 240), lighting="none")
    >>> _ = pl.add_mesh(pv.Sphere(), color="tomato", specular=0.5, smooth_shading=True)
    >>> pl.add_light(pv.Light(position=(2, 2, 2), positional=True, cone_angle=90,
    ...                       attenuation_values=(0, 0, 1)))
    >>> scene, camera, materials, lights = ml.Scene.from_plotter(pl)
    >>> scene.mesh_info[0].normals, camera.resolution, lights
    ('given', (320, 240), Lights(1: 1 point, 0 directional, attenuation='inverse_square'))
    """
    import pyvista as pv
    from vtkmodules.vtkRenderingCore import vtkActor

    if not isinstance(plotter, pv.BasePlotter):
        raise TypeError(f"plotter must be a pyvista.Plotter, got {type(plotter).__name__}")
    scene, mats, skipped = scene_type(), [], []
    for name, actor in plotter.renderer.actors.items():
        mapper = actor.GetMapper() if isinstance(actor, vtkActor) else None
        data = _mapper_input(mapper) if mapper is not None else None
        if data is None or not actor.GetVisibility():
            skipped.append(name)
            continue
        mesh = pv.wrap(data)
        _check_actor(name, actor, mesh)
        smooth = actor.GetProperty().GetInterpolation() != _FLAT
        scene.add_mesh(
            mesh,
            material=len(mats),
            smooth=smooth,
            feature_angle=feature_angle,
            transform=_matrix(actor.GetMatrix()),
        )
        mats.append(_material(actor))
    if not mats:
        raise ValueError(f"the plotter has no visible meshes to shade (skipped: {skipped})")
    materials = Materials(*(np.array(col, dtype=np.float64) for col in zip(*mats, strict=True)))
    shade_kwargs = {
        "ambient_light": (1.0, 1.0, 1.0),
        "specular": "phong",
        "background": tuple(plotter.renderer.GetBackground()),
    }
    return PlotterScene(
        scene, _camera(plotter), materials, _lights(plotter), shade_kwargs, tuple(skipped)
    )
