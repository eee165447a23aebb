"""What the top camera's picture costs, texture by texture: the render and each texture's read-back on this
machine's renderer (run by path: ``python studies/branch_cost/pictures.py OUT.json [REPEATS]``).

One benchmark pile (``aer.benchmark.collector_rate.FIRST_SEED`` + 1000) is reset in this fresh process; then,
``REPEATS`` times per order, the top camera takes a picture (``Camera.capture``) and its textures are read
back one at a time (``RenderCamera.get_picture``), in the shader's order and in the reverse order. The first
read-back after a picture also waits for the render to finish, so a texture's own cost is its median when
read second. Writes ``OUT.json``: median milliseconds of the take, of each texture read first and read
second, and the texture names with the modalities each serves; and the median take-and-read of the
alone pictures' two cameras (the minimal shader: the whole view and one tile), with their sizes.
"""

import json
import sys
import time

import numpy as np


def main(out: str, repeats: int = 30) -> None:
    from aer.benchmark.collector_rate import FIRST_SEED
    from aer.episode.env import AEReorientEnv
    from aer.pushdata.collect import CollectConfig
    from aer_tasks.camera import TOP_CAMERA

    env = AEReorientEnv(CollectConfig().episode, seed=FIRST_SEED + 1000)
    env.reset()
    task = env.task
    camera = task.scene.sensors[TOP_CAMERA]
    textures = dict(camera.config.shader_config.texture_names)
    names = list(textures)
    take, first, second = [], {n: [] for n in names}, {n: [] for n in names}
    for order in (names, names[::-1]):
        for _ in range(repeats + 1):  # the first of each order warms up
            task.scene.update_render(update_sensors=False, update_human_render_cameras=False)
            start = time.perf_counter()
            camera.capture()
            taken = time.perf_counter()
            stamps = []
            for name in order:
                camera.camera.get_picture(name)
                stamps.append(time.perf_counter())
            take.append(taken - start)
            first[order[0]].append(stamps[0] - taken)
            for name, before, after in zip(order[1:], stamps, stamps[1:]):
                second[name].append(after - before)
    # the alone pictures' cameras (tasks/visibility.py: the minimal shader, one int16 texture): the whole view and a tile
    cameras = {"minimal_view": task._visibility_camera._view_camera, "minimal_tile": task._visibility_camera._tile_camera}
    minimal = {name: [] for name in cameras}
    for name, component in cameras.items():
        for _ in range(repeats + 1):
            task.scene.update_render(update_sensors=False, update_human_render_cameras=False)
            start = time.perf_counter()
            component.take_picture()
            component.get_picture("PositionSegmentation")
            minimal[name].append(time.perf_counter() - start)
    sizes = {name: f"{c.get_width()}x{c.get_height()}" for name, c in cameras.items()}
    env.close()
    ms = lambda values: round(1e3 * float(np.median(values[1:])), 2)  # noqa: E731  (the warm-up left out)
    with open(out, "w") as f:
        json.dump({"seed": FIRST_SEED + 1000, "repeats": repeats, "textures": {n: list(m) for n, m in textures.items()},
                   "take_ms": ms(take), "read_first_ms": {n: ms(v) for n, v in first.items() if v},
                   "read_second_ms": {n: ms(v) for n, v in second.items() if v},
                   "minimal_picture_ms": {n: ms(v) for n, v in minimal.items()}, "minimal_sizes": sizes}, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 30)
