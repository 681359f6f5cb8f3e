"""The UR10e through ur_rtde: the `Arm` protocol.

The arm is streamed one servoJ target per tick (`period_s`), and nothing runs unattended: each target kicks the
controller's RTDE watchdog (it watches the command register; the program stops the arm by itself if the PC goes
quiet), and each tick checks that the receive timestamp still advances, checks protective and emergency stop, and
calls the safety monitor (over-force, stale devices). When no stream runs, a background thread keeps the watchdog
fed. A PC that stops streaming leaves the arm at its last target, one tick ahead of where it was. ur_rtde reports
failure as False, never as an exception, so every result is checked.

A measured property of ur_rtde 1.6's control script: after `kickWatchdog` the script stays in its "done" state, and
the next non-realtime command waits for "ready" until the watchdog stops the program. A realtime command
(`getJointTorques`) returns the script to "ready", so the driver sends one before every command that follows kicks.
"""

from __future__ import annotations

import contextlib
import gc
import threading
import time
from collections.abc import Callable

import numpy as np

from v2f.robot.faults import DeviceFault
from v2f.robot.gripper_2f85 import TOOL_OFFSET_M
from v2f.robot.interfaces import ArmState
from v2f.robot.so3 import pose_to_matrix

# ur_rtde's servoJ defaults: how far ahead the controller's servo smooths the target stream, and its gain.
SERVO_LOOKAHEAD_S = 0.1
SERVO_GAIN = 300.0
MAX_SERVO_TIME_S = 0.05  # after a longer pause the next target is reached in one nominal tick
STOP_DECEL_RAD_S2 = 2.0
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
        period_s: float = 0.008,
        reconnect_attempts: int = 2,
    ) -> None:
        self.host, self.tcp_offset_m, self.frequency_hz = host, tcp_offset_m, frequency_hz
        self.stale_s, self.watchdog_hz, self.period_s = stale_s, watchdog_hz, period_s
        self.reconnect_attempts = reconnect_attempts
        self.monitor: Callable[[], None] | None = None  # the safety layer's per-cycle check; raises to abort
        self.control = self.receive = None
        self._kicked = False
        self._stamp = (-1.0, time.monotonic())  # (controller timestamp, when it last changed locally)
        self._lock = threading.RLock()  # one ur_rtde call at a time
        self._moving = False  # inside a servo call: the keepalive does not kick then
        self._servoing = False  # a servo stream was started since the last stop
        self._last_servo_s = -np.inf  # when the last servo target was sent (monotonic)
        self._last_kick_s = 0.0  # when the watchdog was last kicked, by a kick or a servo target (monotonic)
        self._longest_quiet_s = 0.0  # the longest time between two kicks since connect()
        self._keepalive: threading.Thread | None = None
        self._closing = threading.Event()
        self._dead = False  # a call hung on the link: nothing more is sent until a new connect()
        self._hung: list[threading.Thread] = []  # workers whose ur_rtde call outlived its timeout
        self._heap_frozen = False

    # --- connection --------------------------------------------------------------------------------------------

    def connect(self) -> None:
        import rtde_control
        import rtde_receive

        from v2f.hw.preflight import RTDE_CONNECT_TIMEOUT_S, check_controller, within

        if self.control is not None:
            if self._link_alive():
                return
            self.disconnect()  # written off or stale: start again
        for attempt in range(self.reconnect_attempts + 1):
            try:
                check_controller(self.host)  # ur_rtde's constructors would block on a silent or foreign host
                where = f"arm at {self.host}: RTDE"
                self.receive = within(
                    RTDE_CONNECT_TIMEOUT_S,
                    where,
                    lambda: rtde_receive.RTDEReceiveInterface(self.host, self.frequency_hz),
                )
                self.control = within(
                    RTDE_CONNECT_TIMEOUT_S,
                    where,
                    lambda: rtde_control.RTDEControlInterface(self.host, self.frequency_hz),
                )
                break
            except RuntimeError as exc:  # DeviceFault from the pre-flight, or ur_rtde's own
                self.control = self.receive = None
                if attempt == self.reconnect_attempts:
                    reason = str(exc) if isinstance(exc, DeviceFault) else f"arm at {self.host}: cannot connect ({exc})"
                    raise ArmFault(reason) from None
                time.sleep(0.5)
        self._dead, self._hung = False, []
        # The watchdog's kicks come from a thread, and a full collection of a long session's heap holds the
        # interpreter past the watchdog's period (0.4 s at 0.6 M objects in a test session, measured): the heap
        # that exists now is left out of every collection until disconnect().
        if not self._heap_frozen:
            gc.collect()
            gc.freeze()
            self._heap_frozen = True
        self._check(self.control.setTcp([*self.tcp_offset_m, 0.0, 0.0, 0.0]), "setTcp")
        self._check(self.control.setWatchdog(self.watchdog_hz), "setWatchdog")
        self._last_kick_s, self._longest_quiet_s = time.monotonic(), 0.0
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
                # A servo stream kicks the watchdog itself; a kick between its targets could hide one.
                if not self._moving and time.monotonic() - self._last_servo_s > 0.5 / self.watchdog_hz:
                    try:
                        self.control.kickWatchdog()
                    except RuntimeError:  # the link is gone: the kicks stop, and observe() and moves report it
                        return
                    self._kicked = True
                    self._note_kick()

    def disconnect(self) -> None:
        self._closing.set()
        keepalive, self._keepalive = self._keepalive, None
        if keepalive is not None:
            keepalive.join(timeout=2)
        if self._heap_frozen:
            gc.unfreeze()
            self._heap_frozen = False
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

    def _note_kick(self) -> None:
        now = time.monotonic()
        self._longest_quiet_s = max(self._longest_quiet_s, now - self._last_kick_s)
        self._last_kick_s = now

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
            limit_s = 1.0 / self.watchdog_hz
            quiet_s = max(self._longest_quiet_s, time.monotonic() - self._last_kick_s)  # the last gap may run on
            if quiet_s > limit_s:  # this process stalled: the controller's watchdog stopped the program
                return (
                    f"the control program is not running: the RTDE watchdog went {quiet_s * 1e3:.0f} ms without a "
                    f"kick, past its {limit_s * 1e3:.0f} ms"
                )
            return "the control program is not running"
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
            raise ArmFault(f"arm at {self.host}: {self._diagnosis()}")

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

    def controller_time(self) -> tuple[float, float] | None:
        """(the controller's latest timestamp, the local monotonic time it was first seen), or None unconnected."""
        with self._lock:
            if self.receive is None or self._dead:
                return None
            stamp = float(self.receive.getTimestamp())
            if stamp != self._stamp[0]:
                self._stamp = (stamp, time.monotonic())
            return self._stamp

    def observe(self) -> ArmState:
        if self.receive is None:
            raise ArmFault("arm: not connected")
        stamp = self._fresh_timestamp()
        if self.receive.isEmergencyStopped():
            raise ArmFault("arm: emergency stop")
        q, qd = np.array(self.receive.getActualQ()), np.array(self.receive.getActualQd())
        pose = pose_to_matrix(np.array(self.receive.getActualTCPPose()))
        return ArmState(q, qd, pose, stamp, protective_stop=bool(self.receive.isProtectiveStopped()))

    # --- servoing ----------------------------------------------------------------------------------------------

    def _ready(self) -> None:
        if self._kicked:
            # Raises when the control program is not running; the command that follows then reports it.
            with contextlib.suppress(RuntimeError):
                self.control.getJointTorques()
            self._kicked = False

    def servo(self, q_target_rad: np.ndarray, dt_s: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """One servoJ target, reached over `dt_s`; then the tick's checks (fresh data, protective and emergency stop,
        the safety monitor) and a wait to the end of the tick. If the PC stops streaming, the arm holds the last
        target: a stalled stream stops the arm."""
        start = time.monotonic()
        q = [float(v) for v in q_target_rad]
        with self._lock:
            self._moving = True
            try:
                self._ensure_connected()
                # The controller interpolates to the target over `time`: the stream's actual cadence, so that a PC
                # that falls behind its tick slows the arm down instead of moving it in bursts.
                gap = start - self._last_servo_s
                cadence = gap if dt_s < gap <= MAX_SERVO_TIME_S else dt_s
                # The command register is the watchdog's: a servoJ kicks it, and a separate kick would overwrite the
                # command before the controller's loop reads it.
                if not self.control.servoJ(q, 0.0, 0.0, cadence, SERVO_LOOKAHEAD_S, SERVO_GAIN):
                    raise ArmFault(f"arm: servoJ refused ({self._diagnosis()})")
                self._servoing, self._last_servo_s = True, start
                self._note_kick()
                if self.observe().protective_stop:  # raises on stale data and e-stop
                    raise ArmFault("arm: protective stop")
                if self.monitor is not None:
                    self.monitor()
            except DeviceFault:
                raise
            except RuntimeError as exc:  # ur_rtde itself raises when the controller vanished under a call
                self._dead = True
                raise ArmFault(f"arm at {self.host}: servoJ: link lost ({exc})") from None
            finally:
                self._moving = False
        time.sleep(max(0.0, start + dt_s - time.monotonic()))
        return np.asarray(q), ()

    def stop(self) -> bool:
        """Decelerate now, if the link is live (fresh data, connected); False when no stop could be sent: the
        controller's RTDE watchdog then stops the arm by itself within 1 / watchdog_hz."""
        with self._lock:
            if not self._link_alive():
                return False
            self._ready()
            servoing, self._servoing = self._servoing, False
            if servoing and not self._bounded(lambda: self.control.servoStop(STOP_DECEL_RAD_S2), "servoStop"):
                return False
            self._ready()
            return self._bounded(lambda: self.control.stopJ(STOP_DECEL_RAD_S2), "stopJ")
