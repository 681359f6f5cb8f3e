"""The UR10e through ur_rtde: the `Arm` protocol.

Every move is sent asynchronously and then watched, one cycle at a time, so that nothing runs unattended: each cycle
kicks the controller's RTDE watchdog (the program stops the arm by itself if the PC goes quiet), checks that the
receive timestamp still advances, checks protective and emergency stop, and calls the safety monitor (over-force,
stale devices). Between moves a background thread keeps the watchdog fed; it never kicks during a move, so a
controller that hangs mid-move stops the arm. ur_rtde reports failure as False, never as an exception, so every
result is checked.

A measured property of ur_rtde 1.6's control script: after `kickWatchdog` the script stays in its "done" state, and
the next non-realtime command waits for "ready" until the watchdog stops the program. A realtime command
(`getJointTorques`) returns the script to "ready", so the driver sends one before every command that follows kicks.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable

import numpy as np

from v2f.robot.faults import DeviceFault
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.interfaces import ArmState
from v2f.robot.so3 import matrix_to_pose, pose_to_matrix

MAX_TOOL_SPEED_M_S = 3.0  # ur_rtde's own argument limits
MAX_JOINT_SPEED_RAD_S = 3.14
# Interfaces that a ur_rtde call may still be running inside: never called again, and never freed, since freeing
# or disconnecting one under a running call is a native use-after-free.
_ABANDONED: list[object] = []


class ArmFault(DeviceFault):
    """The arm cannot be trusted to move: connection lost, stale data, protective or emergency stop, timeout."""


class URArm:
    def __init__(
        self,
        host: str,
        tcp_offset_m: tuple[float, float, float] = TOOL_OFFSET_M,
        frequency_hz: float = 500.0,
        stale_s: float = 0.1,
        watchdog_hz: float = 10.0,
        cycle_s: float = 0.008,
        reconnect_attempts: int = 2,
        move_timeout_s: float = 30.0,
    ) -> None:
        self.host, self.tcp_offset_m, self.frequency_hz = host, tcp_offset_m, frequency_hz
        self.stale_s, self.watchdog_hz, self.cycle_s = stale_s, watchdog_hz, cycle_s
        self.reconnect_attempts, self.move_timeout_s = reconnect_attempts, move_timeout_s
        self.monitor: Callable[[], None] | None = None  # the safety layer's per-cycle check; raises to abort
        self.control = self.receive = None
        self._kicked = False
        self._stamp = (-1.0, time.monotonic())  # (controller timestamp, when it last changed locally)
        self._lock = threading.RLock()  # one ur_rtde call at a time
        self._moving = False
        self._keepalive: threading.Thread | None = None
        self._closing = threading.Event()
        self._dead = False  # a call hung on the link: nothing more is sent until a new connect()
        self._hung: list[threading.Thread] = []  # workers whose ur_rtde call outlived its timeout

    # --- connection --------------------------------------------------------------------------------------------

    def connect(self) -> None:
        import rtde_control
        import rtde_receive

        from v2f.hw.preflight import check_controller

        if self.control is not None:
            if self._link_alive():
                return
            self.disconnect()  # written off or stale: start again
        for attempt in range(self.reconnect_attempts + 1):
            try:
                check_controller(self.host)  # ur_rtde's constructors would block on a silent or foreign host
                self.receive = rtde_receive.RTDEReceiveInterface(self.host, self.frequency_hz)
                self.control = rtde_control.RTDEControlInterface(self.host, self.frequency_hz)
                break
            except RuntimeError as exc:  # DeviceFault from the pre-flight, or ur_rtde's own
                self.control = self.receive = None
                if attempt == self.reconnect_attempts:
                    reason = str(exc) if isinstance(exc, DeviceFault) else f"arm at {self.host}: cannot connect ({exc})"
                    raise ArmFault(reason) from None
                time.sleep(0.5)
        self._dead, self._hung = False, []
        self._check(self.control.setTcp([*self.tcp_offset_m, 0.0, 0.0, 0.0]), "setTcp")
        self._check(self.control.setWatchdog(self.watchdog_hz), "setWatchdog")
        self._stamp = (float(self.receive.getTimestamp()), time.monotonic())
        self._closing.clear()
        self._keepalive = threading.Thread(target=self._feed_watchdog, daemon=True)
        self._keepalive.start()

    def _feed_watchdog(self) -> None:
        """Between moves: kick the watchdog; always: note when the controller's timestamp last advanced."""
        while not self._closing.wait(0.25 / self.watchdog_hz):
            with self._lock:  # every ur_rtde call under the lock: disconnect() must never race one
                if self._closing.is_set() or self._dead or self.control is None:
                    return
                stamp = float(self.receive.getTimestamp())
                if stamp != self._stamp[0]:
                    self._stamp = (stamp, time.monotonic())
                if not self._moving:
                    self.control.kickWatchdog()
                    self._kicked = True

    def disconnect(self) -> None:
        self._closing.set()
        keepalive, self._keepalive = self._keepalive, None
        if keepalive is not None:
            keepalive.join(timeout=2)
        if not self._lock.acquire(timeout=2):
            self._abandon()  # a move or a kick is stuck inside ur_rtde
            return
        try:
            if (keepalive is not None and keepalive.is_alive()) or any(w.is_alive() for w in self._hung):
                self._abandon()
                return
            control, receive = self.control, self.receive
            self.control = self.receive = None
            if control is not None and self._link_alive(control, receive):
                self._bounded(control.stopScript, "stopScript")
            for interface in (control, receive):
                if interface is not None and not self._dead:
                    self._bounded(interface.disconnect, "disconnect")
            if self._dead:  # a call above hung: it still runs inside the interfaces
                _ABANDONED.extend(i for i in (control, receive) if i is not None)
        finally:
            self._lock.release()

    def _abandon(self) -> None:
        _ABANDONED.extend(i for i in (self.control, self.receive) if i is not None)
        self.control = self.receive = None

    def _link_alive(self, control=None, receive=None) -> bool:
        control, receive = control or self.control, receive or self.receive
        if self._dead or control is None or receive is None:
            return False
        fresh = time.monotonic() - self._stamp[1] <= self.stale_s
        return bool(fresh and control.isConnected() and receive.isConnected())

    def _bounded(self, call: Callable[[], object], what: str, timeout_s: float = 1.0) -> bool:
        """Run a ur_rtde call that may block on a dead link; after a timeout the link is written off."""
        worker = threading.Thread(target=call, daemon=True, name=f"ur_rtde {what}")
        worker.start()
        worker.join(timeout_s)
        if worker.is_alive():
            self._dead = True
            self._hung.append(worker)
            return False
        return True

    def _check(self, ok: bool, what: str) -> None:
        if not ok:
            raise ArmFault(f"arm: {what} failed ({self._diagnosis()})")

    def _diagnosis(self) -> str:
        r = self.receive
        if r is None or not r.isConnected():
            return "not connected"
        # The receive and control links stream separately: give the safety bits a few packets to arrive.
        deadline = time.monotonic() + 4.0 / self.frequency_hz
        while time.monotonic() < deadline and not (r.isEmergencyStopped() or r.isProtectiveStopped()):
            time.sleep(0.002)
        if r.isEmergencyStopped():
            return "emergency stop"
        if r.isProtectiveStopped():
            return "protective stop"
        if self.control is None or not self.control.isProgramRunning():
            return "control program not running"
        return "the controller refused the command"

    def _ensure_connected(self) -> None:
        """A link lost since connect() is never re-established mid-episode: the move is refused, and a new
        connect() (which retries `reconnect_attempts` times) builds fresh interfaces. ur_rtde's own background
        reconnect may have restored the link by then; its program must be running either way."""
        if self.control is None or self.receive is None:
            raise ArmFault("arm: not connected")
        if self._dead:
            raise ArmFault(f"arm at {self.host}: the link stopped answering; reconnect before moving")
        if not (self.control.isConnected() and self.receive.isConnected()):
            raise ArmFault(f"arm at {self.host}: connection lost")
        if not self.control.isProgramRunning():
            raise ArmFault(f"arm at {self.host}: the control program is not running ({self._diagnosis()})")

    # --- state -------------------------------------------------------------------------------------------------

    def _fresh_timestamp(self) -> float:
        """The local time of this reading; ArmFault when the controller's timestamp has not advanced for stale_s."""
        stamp = float(self.receive.getTimestamp())
        now = time.monotonic()
        last, changed_at = self._stamp
        if stamp != last:
            self._stamp = (stamp, now)
        elif now - changed_at > self.stale_s:
            raise ArmFault(
                f"arm: stale data (controller timestamp {stamp:.3f} s unchanged for {(now - changed_at) * 1e3:.0f} ms)"
            )
        return now

    def observe(self) -> ArmState:
        if self.receive is None:
            raise ArmFault("arm: not connected")
        stamp = self._fresh_timestamp()
        if self.receive.isEmergencyStopped():
            raise ArmFault("arm: emergency stop")
        q = np.array(self.receive.getActualQ())
        pose = pose_to_matrix(np.array(self.receive.getActualTCPPose()))
        return ArmState(q, pose, stamp, protective_stop=bool(self.receive.isProtectiveStopped()))

    # --- moves -------------------------------------------------------------------------------------------------

    def _ready(self) -> None:
        if self._kicked:
            # Raises when the control program is not running; the command that follows then reports it.
            with contextlib.suppress(RuntimeError):
                self.control.getJointTorques()
            self._kicked = False

    def _watch(self, start: Callable[[], bool], what: str) -> bool:
        with self._lock:
            self._moving = True
            try:
                return self._run_move(start, what)
            except DeviceFault:
                raise
            except RuntimeError as exc:  # ur_rtde itself raises when the controller vanished under a call
                self._dead = True
                raise ArmFault(f"arm at {self.host}: {what}: link lost ({exc})") from None
            finally:
                self._moving = False

    def _run_move(self, start: Callable[[], bool], what: str) -> bool:
        self._ensure_connected()
        self._ready()
        before = self.control.getAsyncOperationProgressEx().operationId()
        if not start():
            raise ArmFault(f"arm: {what} refused ({self._diagnosis()})")
        deadline = time.monotonic() + self.move_timeout_s
        while True:
            time.sleep(self.cycle_s)
            self._kicked = True
            if not self.control.kickWatchdog():
                self.stop()
                raise ArmFault(f"arm: {what}: watchdog kick failed ({self._diagnosis()})")
            state = self.observe()  # raises on stale data and e-stop
            if state.protective_stop:
                raise ArmFault(f"arm: {what}: protective stop")
            if self.monitor is not None:
                self.monitor()
            status = self.control.getAsyncOperationProgressEx()
            if status.operationId() != before and not status.isAsyncOperationRunning():
                break
            if not self.control.isProgramRunning():
                raise ArmFault(f"arm: {what}: control program stopped ({self._diagnosis()})")
            if time.monotonic() > deadline:
                self.stop()
                raise ArmFault(f"arm: {what} did not finish within {self.move_timeout_s:.0f} s")
        self._ready()
        return True

    def move_joints(self, q: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> bool:
        speed = min(speed_rad_s, MAX_JOINT_SPEED_RAD_S)
        return self._watch(lambda: self.control.moveJ([float(v) for v in q], speed, accel_rad_s2, True), "moveJ")

    def move_linear(self, pose: np.ndarray, speed_m_s: float, accel_m_s2: float) -> bool:
        target = [float(v) for v in matrix_to_pose(np.asarray(pose, float))]
        speed = min(speed_m_s, MAX_TOOL_SPEED_M_S)
        return self._watch(lambda: self.control.moveL(target, speed, accel_m_s2, True), "moveL")

    def stop(self) -> bool:
        """Decelerate now, if the link is live (fresh data, connected); False when no stop could be sent: the
        controller's RTDE watchdog then stops the arm by itself within 1 / watchdog_hz."""
        with self._lock:
            if not self._link_alive():
                return False
            self._ready()
            return self._bounded(lambda: self.control.stopL(2.0), "stopL")
