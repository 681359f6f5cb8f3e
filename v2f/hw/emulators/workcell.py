"""The whole workcell emulated on the twin (shadow mode): a dry run of `--backend hw` moves the simulated robot.

One process owns a `SimWorld` and steps it in real time. Around it, every device speaks its real protocol:
the UR controller (RTDE, dashboard, script ports) drives the twin's arm servos, the URCap socket and a Modbus RTU
pty drive the twin's 2F-85 firmware, the load-cell pty streams the twin's pad force in the documented line
protocol, and an HTTP MJPEG stream serves the twin's stereo pair side by side, as a UVC ZED would.

`v2f hw emulate --dir D` writes into D: `hw.toml` (a hardware config pointing at all of it), `zed.conf` (a ZED
calibration file for the twin's cameras), and the links `loadcell` and `gripper-rtu` to the ptys.
"""

from __future__ import annotations

import copy
import json
import threading
import time
from dataclasses import replace
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from queue import Empty, Queue

import numpy as np

import v2f.sim  # noqa: F401  (GL backend first)
from v2f.hw.config import CameraConfig, GripperConfig, HardwareConfig, LoadCellConfig, RobotConfig, to_toml
from v2f.hw.emulators.loadcell import LoadCellEmulator
from v2f.hw.emulators.robotiq_modbus import RobotiqModbusEmulator
from v2f.hw.emulators.robotiq_socket import RegisterGripper, RobotiqSocketEmulator
from v2f.hw.emulators.ur import UREmulator
from v2f.io import atomic_write_text
from v2f.robot.ur10e import CONTROL_PERIOD_S
from v2f.sim.backend import SimCamera, SimWorld
from v2f.sim.config import SceneConfig
from v2f.sim.snapshot import make_twin


class TwinGripper(RegisterGripper):
    """The Robotiq registers on the twin's gripper firmware."""

    def __init__(self, world: SimWorld, lock: threading.RLock) -> None:
        self.world, self.lock = world, lock
        self.request = {"POS": 0, "SPE": 255, "FOR": 0, "GTO": 0}
        self.fault_override = 0  # an injected fault code (0: none)

    def set(self, key: str, value: int) -> None:
        with self.lock:
            fw = self.world.firmware
            if key == "ACT":  # a reset clears the request and any fault; activation completes at once here
                if value and not fw.registers.act:
                    fw.activate()
                elif not value:
                    fw.registers.act, fw.registers.sta, fw.registers.gto, fw.registers.flt = 0, 0, 0, 0
                    self.request["GTO"] = 0
                return
            if key in self.request:
                self.request[key] = min(int(value), 255)
                if self.request["GTO"]:
                    fw.request(self.request["POS"], self.request["SPE"], self.request["FOR"])

    def status(self) -> dict[str, int]:
        with self.lock:
            r = self.world.firmware.registers
            return {
                "ACT": r.act,
                "GTO": r.gto,
                "STA": r.sta,
                "OBJ": r.obj,
                "FLT": self.fault_override or r.flt,
                "PRE": r.pos_request,
                "POS": r.position,
                "SPE": r.speed,
                "FOR": r.force,
                "ATR": 0,
                "ARD": 0,
            }


class Workcell:
    def __init__(
        self,
        scene: SceneConfig,
        cultivar: str,
        hydration: str,
        seed: int,
        directory: Path,
        host: str = "127.0.0.1",
        gripper_port: int = 63352,
        camera_port: int = 8765,
        loadcell_rate_hz: float = 200.0,
    ) -> None:
        self.lock = threading.RLock()
        self.twin = make_twin(scene, cultivar, hydration, seed)
        self.world = SimWorld(self.twin, seed=seed)
        self.rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(11,)))
        w = self.world
        self.ur = UREmulator(host, q0=w.data.qpos[w.arm_qpos].copy(), drive=self._drive)
        self.ur.extra_dashboard = self._dashboard
        self.gripper = TwinGripper(w, self.lock)
        self.socket = RobotiqSocketEmulator(self.gripper, port=gripper_port, host=host)
        self.modbus = RobotiqModbusEmulator(self.gripper)
        self.loadcell = LoadCellEmulator(loadcell_rate_hz)
        self.camera = SimCamera(w.twin)
        self._frames: Queue = Queue()
        self._camera_server = ThreadingHTTPServer((host, camera_port), self._camera_handler())
        self._camera_server.daemon_threads = True
        self.peak_force_n = 0.0
        self.directory = Path(directory)
        self.config = self._write_files(host, gripper_port, camera_port)

    # --- files for the hardware backend -------------------------------------------------------------------------

    def _write_files(self, host: str, gripper_port: int, camera_port: int) -> HardwareConfig:
        from v2f.hw.zed import write_zed_conf

        d = self.directory
        d.mkdir(parents=True, exist_ok=True)
        intrinsics = self.camera.intrinsics()
        write_zed_conf(d / "zed.conf", intrinsics, "VGA")
        for name, target in (("loadcell", self.loadcell.url), ("gripper-rtu", self.modbus.url)):
            link = d / name
            link.unlink(missing_ok=True)
            link.symlink_to(target)
        config = HardwareConfig(
            # stale_s and the watchdog: the emulators share this machine's cores with the controller, and a stall of
            # either, plus the twin's catching up after it, outlasts 0.1 s on a busy machine (measured: the
            # watchdog expired at the lift on 2 cores); a real cell keeps 0.1 s and 10 Hz.
            robot=RobotConfig(host=host, rtde_frequency_hz=125.0, stale_s=0.3, watchdog_hz=3.0),
            gripper=GripperConfig(url=f"socket://{host}:{gripper_port}"),
            loadcell=LoadCellConfig(url=str((d / "loadcell").resolve()), stale_s=0.3),
            camera=CameraConfig(
                source=f"http://{host}:{camera_port}/zed.mjpg",
                calibration_file="zed.conf",
                resolution="VGA",
                camera_to_base=tuple(intrinsics.camera_to_world.ravel()),
                flush_frames=0,
            ),
        )
        header = (
            "# Generated by `v2f hw emulate`: the hardware backend pointed at the twin-backed emulators.\n"
            f'# Modbus RTU instead of the socket: [gripper] url = "rtu://{(d / "gripper-rtu").resolve()}"\n\n'
        )
        atomic_write_text(d / "hw.toml", header + to_toml(config))
        return replace(config, source=d / "hw.toml")

    # --- the twin ------------------------------------------------------------------------------------------------

    def _drive(self, q: np.ndarray) -> np.ndarray:
        w = self.world
        w.servos.command(q)
        return w.data.qpos[w.arm_qpos].copy()

    def _dashboard(self, command: str) -> str | None:
        if command != "emulate summary":
            return None
        with self.lock:
            fruit = self.world.fruit_pose()[:3] - self.world.base
            place = np.array([*self.twin.config.place_stand_m, 0.0]) - self.world.base
            return json.dumps(
                {
                    "time_s": float(self.world.data.time),
                    "peak_force_n": self.peak_force_n,
                    "fruit_position_m": fruit.round(4).tolist(),
                    "fruit_on_place_stand": bool(np.linalg.norm(fruit[:2] - place[:2]) < 0.02),
                    "controller_events": self.ur.controller.state.events[-8:],  # why a program stopped
                }
            )

    def _camera_handler(self):
        workcell = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                import cv2

                if self.path != "/zed.mjpg":
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                try:
                    while True:
                        reply: Queue = Queue()
                        workcell._frames.put(reply)
                        left, right = reply.get(timeout=5.0)
                        side_by_side = cv2.cvtColor(np.hstack([left, right]), cv2.COLOR_RGB2BGR)
                        _, jpeg = cv2.imencode(".jpg", side_by_side, [cv2.IMWRITE_JPEG_QUALITY, 95])
                        self.wfile.write(
                            b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(jpeg)
                            + jpeg.tobytes()
                            + b"\r\n"
                        )
                except (BrokenPipeError, ConnectionResetError, Empty):
                    return

            def log_message(self, *args) -> None:
                pass

        return Handler

    def _render_frames(self, stop: threading.Event) -> None:
        """Render requested frames from a copy of the world's state, so that physics never waits for a render.
        The renderer lives on this thread, which owns its GL context."""
        import mujoco

        from v2f.sim.render import StereoRenderer
        from v2f.sim.scene import CAMERAS

        view = copy.copy(self.twin)
        view.data = mujoco.MjData(self.twin.model)
        with StereoRenderer(view) as renderer:
            while not stop.is_set():
                try:
                    reply = self._frames.get(timeout=0.1)
                except Empty:
                    continue
                with self.lock:
                    mujoco.mj_copyData(view.data, self.twin.model, self.world.data)
                reply.put((renderer.rgb(CAMERAS[0]), renderer.rgb(CAMERAS[1])))

    def run(self, stop: threading.Event) -> None:
        """Step the twin in real time, with the camera's renders on a thread of their own."""
        threading.Thread(target=self._camera_server.serve_forever, daemon=True).start()
        threading.Thread(target=self._render_frames, args=(stop,), daemon=True).start()
        with self.socket, self.modbus, self.loadcell:
            w = self.world
            next_tick = time.monotonic()
            while not stop.is_set():
                with self.lock:
                    self.ur.controller.tick()
                    w.step(w._chunk)
                    force = w.load_cell_true_n()
                self.peak_force_n = max(self.peak_force_n, force)
                self.loadcell.force_n = force + self.rng.normal(0.0, w.load_cell_noise_n)
                next_tick += CONTROL_PERIOD_S / self.ur.speed
                lag = next_tick - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                elif lag < -0.05:
                    next_tick = time.monotonic()
        self._camera_server.shutdown()
        self.ur.close()
