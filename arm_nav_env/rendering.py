"""Pygame drawing of the arm, its obstacles and the target. Imported lazily by the env.

The only module that imports pygame. Frames fit the reachable disk of radius
``l1 + l2``; world y points up.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from arm_nav_env.kinematics import elbow_position, forward_kinematics
from arm_nav_env.scenario import Scenario

try:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame
    from pygame import gfxdraw
except ImportError as error:  # pragma: no cover - exercised only without pygame
    raise DependencyNotInstalled(
        'pygame is not installed; run `pip install "arm-nav-env[render]"`'
    ) from error

BACKGROUND = (247, 247, 244)
WORKSPACE = (236, 238, 242)
WORKSPACE_EDGE = (170, 176, 190)
OBSTACLE = (214, 88, 74)
OBSTACLE_EDGE = (160, 52, 42)
SENSING_BAND = (246, 214, 206)
TARGET = (56, 166, 96)
TARGET_EDGE = (30, 110, 60)
LINK1 = (52, 64, 92)
LINK2 = (66, 120, 204)
JOINT = (250, 250, 250)
END_EFFECTOR = (240, 150, 40)
TRAIL = (120, 130, 200)
TEXT = (40, 44, 52)


OFFSCREEN_DRIVERS = ("offscreen", "dummy")
"""SDL video drivers that show nothing: ``human`` mode draws there without waiting for real time."""


def headless() -> bool:
    """A Linux machine with no display to open a window on (and no SDL driver chosen by the user)."""
    return (
        os.name == "posix"
        and os.uname().sysname == "Linux"
        and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and not os.environ.get("SDL_VIDEODRIVER")
    )


class ArmRenderer:
    """Draws frames for one env. ``draw`` returns an ``(H, W, 3)`` uint8 array in rgb_array mode."""

    def __init__(
        self,
        l1: float,
        l2: float,
        render_mode: str,
        fps: int,
        size: int = 600,
        sensing_band: float | None = None,
    ) -> None:
        """``sensing_band``: draw a band of this width around each obstacle (a controller's d_max), or none."""
        self.l1, self.l2 = l1, l2
        self.sensing_band = sensing_band
        self.render_mode = render_mode
        self.fps = fps
        self.size = size
        self.scale = (size / 2 - 14) / (l1 + l2)  # pixels per metre
        if render_mode == "human":
            # Only the display, not pygame.init(): the mixer would probe audio devices.
            # rgb_array needs no display at all, so it works headless without SDL warnings.
            if headless():
                # SDL would probe Wayland first and print "XDG_RUNTIME_DIR is invalid" before falling
                # back to drawing offscreen; go there directly, and skip the real-time wait nobody sees.
                os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
            pygame.display.init()
            self.window = pygame.display.set_mode((size, size))
            pygame.display.set_caption("TwoLinkArmObstacles-v0")
            # Keep real time only where a window shows it.
            self.clock = None if pygame.display.get_driver() in OFFSCREEN_DRIVERS else pygame.time.Clock()
        else:
            self.window = None
            self.clock = None
        self.surface = pygame.Surface((size, size))
        # What does not move within an episode (workspace, obstacles, target, start), drawn once per scenario.
        self._still = pygame.Surface((size, size))
        self._still_scenario: Scenario | None = None
        pygame.font.init()
        self.font = pygame.font.Font(None, 20)

    def to_screen(self, x: float, y: float) -> tuple[int, int]:
        """Pixel ``(column, row)`` of the world point ``(x, y)`` in m."""
        half = self.size / 2
        return round(half + x * self.scale), round(half - y * self.scale)

    def _disk(
        self, surface: Any, x: float, y: float, radius: float, fill: tuple[int, int, int], edge=None
    ) -> None:
        cx, cy = self.to_screen(x, y)
        pixels = max(1, round(radius * self.scale))
        gfxdraw.filled_circle(surface, cx, cy, pixels, fill)
        gfxdraw.aacircle(surface, cx, cy, pixels, edge or fill)

    def _thick_line(self, start: tuple[float, float], end: tuple[float, float], width: float, colour) -> None:
        (x0, y0), (x1, y1) = self.to_screen(*start), self.to_screen(*end)
        length = math.hypot(x1 - x0, y1 - y0)
        if length < 1e-9:
            return
        nx, ny = -(y1 - y0) / length * width / 2, (x1 - x0) / length * width / 2
        corners = [(x0 + nx, y0 + ny), (x1 + nx, y1 + ny), (x1 - nx, y1 - ny), (x0 - nx, y0 - ny)]
        gfxdraw.aapolygon(self.surface, corners, colour)
        gfxdraw.filled_polygon(self.surface, corners, colour)

    def draw(
        self,
        *,
        scenario: Scenario,
        theta1: float,
        theta2: float,
        trail: Sequence[tuple[float, float]],
        info: dict[str, Any],
    ) -> np.ndarray | None:
        """Draw one frame of the arm at ``(θ1, θ2)`` in ``scenario``."""
        l1, l2 = self.l1, self.l2
        surface = self.surface
        if scenario != self._still_scenario:
            self._draw_still(scenario)
        surface.blit(self._still, (0, 0))
        if len(trail) > 1:
            points = [self.to_screen(*p) for p in trail]
            pygame.draw.lines(surface, TRAIL, False, points, 2)
            pygame.draw.aalines(surface, TRAIL, False, points)
        elbow = tuple(float(v) for v in elbow_position(theta1, l1))
        tip = tuple(float(v) for v in forward_kinematics(theta1, theta2, l1, l2))
        self._thick_line((0.0, 0.0), elbow, 9, LINK1)
        self._thick_line(elbow, tip, 7, LINK2)
        for point, radius in (((0.0, 0.0), 7), (elbow, 5)):
            cx, cy = self.to_screen(*point)
            gfxdraw.filled_circle(surface, cx, cy, radius, JOINT)
            gfxdraw.aacircle(surface, cx, cy, radius, LINK1)
        cx, cy = self.to_screen(*tip)
        gfxdraw.filled_circle(surface, cx, cy, 5, END_EFFECTOR)
        gfxdraw.aacircle(surface, cx, cy, 5, LINK1)
        self._status(info)

        if self.render_mode == "human":
            self.window.blit(surface, (0, 0))
            pygame.event.pump()
            pygame.display.flip()
            if self.clock is not None:
                self.clock.tick(self.fps)
            return None
        return _pixels(surface)

    def _draw_still(self, scenario: Scenario) -> None:
        """The workspace, the obstacles (and their sensing bands), the target and the start, into the layer
        every frame of ``scenario`` starts from."""
        l1, l2 = self.l1, self.l2
        surface = self._still
        surface.fill(BACKGROUND)
        self._disk(surface, 0.0, 0.0, l1 + l2, WORKSPACE, WORKSPACE_EDGE)
        inner = abs(l1 - l2)
        if inner > 0:
            self._disk(surface, 0.0, 0.0, inner, BACKGROUND, WORKSPACE_EDGE)
        if self.sensing_band is not None:
            for ox, oy, r in scenario.obstacles:
                self._disk(surface, ox, oy, r + self.sensing_band, SENSING_BAND)
        for ox, oy, r in scenario.obstacles:
            self._disk(surface, ox, oy, r, OBSTACLE, OBSTACLE_EDGE)
        px, py = scenario.target
        cx, cy = self.to_screen(px, py)
        halo = max(9, round(scenario.target_radius * self.scale) + 6)  # a small target stays findable
        gfxdraw.aacircle(surface, cx, cy, halo, TARGET)
        gfxdraw.aacircle(surface, cx, cy, halo - 1, TARGET)
        self._disk(surface, px, py, max(scenario.target_radius, 2.5 / self.scale), TARGET, TARGET_EDGE)
        sx, sy = self.to_screen(*scenario.start)
        gfxdraw.aacircle(surface, sx, sy, 5, TRAIL)
        self._still_scenario = scenario

    def _status(self, info: dict[str, Any]) -> None:
        if not info:
            return
        parts = [
            f"t = {info.get('time', 0.0):5.1f} s",
            f"distance {info.get('distance', math.nan):5.2f} m",
            f"clearance {min(info.get('clearance', math.inf), 99.0):5.2f} m",
        ]
        reason = info.get("termination_reason")
        if reason:
            parts.append(reason.upper())
        text = self.font.render("    ".join(parts), True, TEXT)
        self.surface.blit(text, (10, self.size - 22))

    def close(self) -> None:
        """Close the window, if any."""
        if self.window is not None:
            pygame.display.quit()
            self.window = None


def _pixels(surface: Any) -> np.ndarray:
    """``surface`` as a new ``(H, W, 3)`` uint8 array: its RGB bytes row by row in one C copy (a third of
    the time of copying ``pixels3d``'s strided view)."""
    width, height = surface.get_size()
    return np.frombuffer(bytearray(pygame.image.tobytes(surface, "RGB")), dtype=np.uint8).reshape(
        height, width, 3
    )


def caption_frame(frame: np.ndarray, text: str, height: int = 28) -> np.ndarray:
    """``frame`` with a caption bar of ``text`` on top, for side-by-side videos."""
    return np.concatenate([_caption_strip(frame.shape[1], text, height), frame], axis=0)


@functools.lru_cache(maxsize=16)
def _caption_strip(width: int, text: str, height: int) -> np.ndarray:
    """The caption bar as ``(height, width, 3)`` uint8, read-only: every frame of a clip has the same one."""
    pygame.font.init()
    font = pygame.font.Font(None, 24)
    bar = pygame.Surface((width, height))
    bar.fill((40, 44, 52))
    label = font.render(text, True, (240, 240, 240))
    bar.blit(label, (10, (height - label.get_height()) // 2))
    strip = _pixels(bar)
    strip.flags.writeable = False
    return strip
