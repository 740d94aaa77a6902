"""`taichi-mps view SCENE`: a ti.GUI window that steps the simulation live.

Each frame steps the simulation for about ``STEP_BUDGET`` seconds of wall time (at least one step, or
exactly ``steps_per_frame`` steps), renders the particles with render.FrameRenderer (the same picture
as the run's video, with the time stamp top left) and blits it with ``gui.set_image``; the steps per
second, the step count, the colouring and the state are drawn at the bottom.

Keys: Space pauses and resumes, s steps once (when paused), r resets to t = 0, c cycles the colouring
(material, speed, pressure), q or Esc quits. At the scene's end time the viewer pauses; Space runs on
past it. On divergence it pauses with the diagnosis on screen (and on stderr); r resets.
"""
import collections
import ctypes
import ctypes.util
import os
import sys
import time

import numpy as np

from .errors import Diverged, SceneError, UsageError

COLORINGS = ("material", "speed", "pressure", "viscosity")
STEP_BUDGET = 1.0 / 30.0        # wall seconds of stepping per frame (automatic steps per frame)
KEYS_HELP = "Space pause  s step  r reset  c colour  q quit"


def display_problem():
    """None when a window can be opened here, else a sentence saying why not."""
    if not sys.platform.startswith("linux"):
        return None                      # macOS, Windows: ti.GUI uses the native window system
    name = os.environ.get("DISPLAY")
    if not name:
        return "no display ($DISPLAY is not set): taichi-mps view needs a window; run it on a desktop, " \
               "or write a video with taichi-mps run"
    lib = ctypes.util.find_library("X11")
    if lib is None:
        return None                      # cannot check; ti.GUI reports it
    try:
        x11 = ctypes.CDLL(lib)
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        handle = x11.XOpenDisplay(None)
    except (OSError, AttributeError):
        return None
    if not handle:
        return f"cannot open the display {name!r}: taichi-mps view needs a window; run it on a desktop, " \
               "or write a video with taichi-mps run"
    x11.XCloseDisplay(handle)
    return None


def _window(scene, particles):
    w = scene.output["window"]
    if w:
        return (w[0][0], w[0][1], w[1][0], w[1][1])
    return (*map(float, particles.domain_min), *map(float, particles.domain_max))


class Viewer:
    """The live view of one scene; ``show_gui=False`` runs it without a window (tests)."""

    def __init__(self, scene, particles, arch="cpu", resolution=None, steps_per_frame=None,
                 show_gui=True):
        import taichi as ti
        from render import FrameRenderer
        self.ti = ti
        self.scene = scene
        self.particles = particles
        self.arch = arch
        self.steps_per_frame = steps_per_frame
        names = particles.material_names
        colors = {m: scene.materials[m]["color"] for m in names
                  if scene.materials[m]["color"] is not None} or None
        width = int(resolution or min(scene.output["resolution"], 1280))
        self.renderer = FrameRenderer(_window(scene, particles), scene.spacing, names, colors=colors,
                                      width=width, title=scene.name,
                                      arch="gpu" if arch != "cpu" else "cpu")
        self.color_by = scene.output["color_by"]
        self.paused = False
        self.running = True
        self.at_end = False             # paused at the scene's end time
        self.past_end = False           # running on past it
        self.message = None
        self.rates = collections.deque(maxlen=60)     # (wall time, steps) of recent frames
        self.sim = None
        self.reset()
        w, h = self.renderer.size
        try:
            self.gui = ti.GUI(f"taichi-mps view: {scene.name}", res=(w, h), show_gui=show_gui)
        except RuntimeError as e:            # ti.GUI could not open a window after all
            raise UsageError(f"cannot open a window ({str(e).splitlines()[0][:120]}); taichi-mps view "
                             "needs a display") from None
        self.image = None

    # ------------------------------------------------------------ state

    def reset(self):
        from .cli import emitted_estimate
        from .simulation import Simulation
        self.sim = Simulation(self.scene, self.particles, extra_capacity=emitted_estimate(self.scene))
        self.walls = self.sim.state.wall_positions()
        self.at_end = self.past_end = False
        self.message = None
        self.rates.clear()

    def steps_per_second(self):
        if len(self.rates) < 2:
            return 0.0
        (t0, s0), (t1, s1) = self.rates[0], self.rates[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 else 0.0

    def key(self, key):
        """Handle one key press (ti.GUI key names)."""
        ti = self.ti
        if key in ("q", ti.GUI.ESCAPE, ti.GUI.EXIT):
            self.running = False
        elif key == ti.GUI.SPACE:
            self.paused = not self.paused
            if not self.paused and self.at_end:
                self.past_end = True
        elif key == "s":
            self.paused = True
            if self.at_end:
                self.past_end = True
            self.advance(1)
        elif key == "r":
            self.reset()
        elif key == "c":
            self.color_by = COLORINGS[(COLORINGS.index(self.color_by) + 1) % len(COLORINGS)]

    def advance(self, steps=None):
        """Step ``steps`` times, or for STEP_BUDGET seconds (at least once)."""
        if self.message:                 # diverged: nothing to step until a reset
            return
        sim = self.sim
        start = time.perf_counter()
        done = 0
        try:
            while True:
                end = self.scene.end_time
                if not self.past_end and sim.time >= end * (1 - 1e-12):
                    self.paused = self.at_end = True
                    break
                dt = sim.step(dt_cap=float("inf") if self.past_end else end - sim.time)
                if not self.past_end and end - sim.time < 1e-9 * dt:
                    sim.time = end
                done += 1
                if steps is not None:
                    if done >= steps:
                        break
                elif self.steps_per_frame is not None:
                    if done >= self.steps_per_frame:
                        break
                elif time.perf_counter() - start >= STEP_BUDGET:
                    break
            if sim.removed:
                sim.reorder()
        except Diverged as e:
            self.paused = True
            self.message = "diverged (r resets)"
            print(f"error: {e.diagnosis}", file=sys.stderr)

    # ------------------------------------------------------------ picture

    def frame(self):
        from render.overlay import _line_height, _margin, put_text
        from .video import SCALARS
        a = self.sim.state.moving_arrays()
        scalar = name = None
        if self.color_by in SCALARS:
            name, fn = SCALARS[self.color_by]
            scalar = fn(a)
        img = self.renderer.frame(a["position"], a["material"], self.walls, time=self.sim.time,
                                  scalar=scalar, scalar_name=name)
        if self.message:
            state = self.message
        elif self.paused:
            state = "end time reached (Space runs on)" if self.at_end and not self.past_end else "paused"
        else:
            state = "running"
        m, lh = _margin(img), _line_height(img)
        tc = self.renderer.text_color
        h = img.shape[0]
        put_text(img, f"{self.steps_per_second():.0f} steps/s   {self.sim.steps:,} steps   "
                 f"{len(a['position']):,} particles   colour: {self.color_by}   {state}",
                 (m, h - m - lh - 4), tc)
        put_text(img, KEYS_HELP, (m, h - m), tc)
        return img

    def show(self):
        img = self.frame()
        self.image = img
        # ti.GUI indexes images [x, y] with y up
        self.gui.set_image(np.ascontiguousarray(img.transpose(1, 0, 2)[:, ::-1]))

    def window_image(self):
        """The window's current content as (H, W, 3) uint8 RGB."""
        a = self.gui.get_image()                      # (W, H, 4) float, y up
        rgb = np.clip(np.rint(a[:, ::-1, :3] * 255.0), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(rgb.transpose(1, 0, 2))

    def loop(self, frames=None, screenshot=None):
        ti = self.ti
        n = 0
        while self.running and self.gui.running:
            for e in self.gui.get_events(ti.GUI.PRESS):
                self.key(e.key)
            if not self.running:
                break
            if not self.paused:
                self.advance()
            self.rates.append((time.perf_counter(), self.sim.steps))
            self.show()
            n += 1
            last = frames is not None and n >= frames
            if last and screenshot:
                save_png(screenshot, self.window_image())
            self.gui.show()
            if last:
                break
        if screenshot and (frames is None or n < frames) and self.image is not None:
            save_png(screenshot, self.image)
        self.gui.close()


def save_png(path, rgb):
    import cv2
    path = os.fspath(path)
    if not cv2.imwrite(path, np.ascontiguousarray(rgb[:, :, ::-1])):
        raise UsageError(f"{path}: cannot write the screenshot")


def view(scene, arch="cpu", resolution=None, steps_per_frame=None, frames=None, screenshot=None):
    """The `view` command: exit code."""
    problem = display_problem()
    if problem:
        raise UsageError(problem)
    from .cli import _prepare, init_taichi
    particles = _prepare(scene)
    if scene.solver["sound_speed"] is None:
        from .physics.initial import default_sound_speed
        if default_sound_speed(scene, particles) is None:
            raise SceneError(scene.path, "solver.sound_speed", "no height or inflow speed to derive it from",
                             "solver.sound_speed set in m/s")
    init_taichi(arch, scene.solver["precision"])
    viewer = Viewer(scene, particles, arch, resolution, steps_per_frame)
    viewer.loop(frames, screenshot)
    return 0
