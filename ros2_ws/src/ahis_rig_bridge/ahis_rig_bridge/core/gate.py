"""The bridge's command gate: what the DACs get, given commands, safety, watchdog and link.

Rules (ARCHITECTURE.md "Safety"; RIG_BRIDGE_PROTOCOL.md):

- a tripped SafetyStatus → zero motor speed (latched by the safety monitor);
- the motor-speed command stream stops for longer than ``command_timeout_s`` →
  zero motor speed (command watchdog); the same for the disturbance stream;
- link loss → zero motor speed and zero disturbance, **latched**: when the link
  comes back, data flows again but the outputs stay at zero until a deliberate
  reset (the bridge's reset service, or an operator's safety reset, seen as the
  SafetyStatus going from tripped to not tripped after the loss). The bridge
  never re-arms anything itself;
- every motor command is clamped to ±MAX_MOTOR_SPEED_RAD_S (ahis_common.limits);
  non-finite values are rejected (counted, the previous value is not renewed, so
  the watchdog zeros the output if only bad values arrive);
- ``pair_commands`` (emulated-time runs against a lockstep device): a command frame
  carries the sequence of the older of the two commands while the disturbance stream
  is live, so a device that waits for the frame answering sample k applies the motor
  and the roll-moment command of k together, as the plant's lockstep does. Off (real
  time): the frame carries the motor command's sequence, which the device's
  command-lag check reads, and a slow disturbance stream cannot make it stale.

Pure: times are passed in (seconds, any monotonic clock).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ahis_common.limits import MAX_MOTOR_SPEED_RAD_S, MAX_ROLL_MOMENT_NM


@dataclass(frozen=True)
class GateOutput:
    motor_speed_rad_s: float
    roll_moment_nm: float
    motor_enabled: bool
    stop: bool
    reasons: tuple[str, ...]       # why the motor is held at zero (empty: following commands)
    sequence: int                  # the frame's sequence: the motor command's (paired: the older command's)


@dataclass
class CommandGate:
    command_timeout_s: float
    max_motor_speed_rad_s: float = MAX_MOTOR_SPEED_RAD_S
    pair_commands: bool = False
    motor_rad_s: float = 0.0
    moment_nm: float = 0.0
    motor_seq: int = 0
    motor_time: float | None = None
    moment_seq: int = 0
    moment_time: float | None = None
    tripped: bool = False
    trip_reason: str = ""
    link_up: bool = False
    link_stop_latched: bool = False
    link_stop_reason: str = ""
    rejected_commands: int = 0
    clamped_commands: int = 0
    _trip_seen_since_loss: bool = field(default=False, repr=False)

    def __post_init__(self) -> None:
        if not (self.command_timeout_s > 0):
            raise ValueError(f"command_timeout_s must be > 0, got {self.command_timeout_s}")

    # --- inputs -------------------------------------------------------------
    def motor_command(self, speed_rad_s: float, sequence: int, now: float) -> str | None:
        """Take a motor-speed command; returns an error text when it is rejected.

        A finite command beyond ±``max_motor_speed_rad_s`` is clamped (counted in ``clamped_commands``);
        a non-finite one is ignored (counted in ``rejected_commands``) and does not renew the watchdog.

        Parameters
        ----------
        speed_rad_s : float
            Commanded motor speed [rad/s].
        sequence : int
            The ADC sequence the command answers (carried in the command frame).
        now : float
            Arrival time [s], on the monotonic clock passed to :meth:`output`.

        Returns
        -------
        str or None
            Why the command was rejected, or None when it was taken (possibly clamped).
        """
        if not math.isfinite(speed_rad_s):
            self.rejected_commands += 1
            return f"motor speed command {speed_rad_s!r} rad/s is not finite; ignored"
        lim = self.max_motor_speed_rad_s
        if abs(speed_rad_s) > lim:
            self.clamped_commands += 1
            speed_rad_s = math.copysign(lim, speed_rad_s)
        self.motor_rad_s, self.motor_seq, self.motor_time = speed_rad_s, int(sequence), now
        return None

    def disturbance_command(self, moment_nm: float, now: float, sequence: int = 0) -> str | None:
        """Take a roll-moment (disturbance) command; returns an error text when it is rejected.

        A finite command beyond ±MAX_ROLL_MOMENT_NM is clamped (counted in ``clamped_commands``),
        like the motor's; a non-finite one is ignored (counted in ``rejected_commands``).

        Parameters
        ----------
        moment_nm : float
            Commanded roll moment [N·m].
        now : float
            Arrival time [s], on the monotonic clock passed to :meth:`output`.
        sequence : int, optional
            The ADC sequence the command answers (used by ``pair_commands``).

        Returns
        -------
        str or None
            Why the command was rejected, or None when it was taken.
        """
        if not math.isfinite(moment_nm):
            self.rejected_commands += 1
            return f"roll moment command {moment_nm!r} N·m is not finite; ignored"
        if abs(moment_nm) > MAX_ROLL_MOMENT_NM:
            self.clamped_commands += 1
            moment_nm = math.copysign(MAX_ROLL_MOMENT_NM, moment_nm)
        self.moment_nm, self.moment_seq, self.moment_time = moment_nm, int(sequence), now
        return None

    def safety_status(self, tripped: bool, reason: str = "") -> bool:
        """Take a SafetyStatus; returns True when it cleared the link-stop latch.

        Parameters
        ----------
        tripped : bool
            Whether the safety monitor is tripped (the motor is held at zero while it is).
        reason : str, optional
            The trip reason, shown in the output's ``reasons``.

        Returns
        -------
        bool
            True when this status (not tripped, after a tripped one seen since the link loss, with the
            link up) cleared the link-stop latch.
        """
        was = self.tripped
        self.tripped, self.trip_reason = bool(tripped), reason
        if self.link_stop_latched and tripped:
            self._trip_seen_since_loss = True
        if self.link_stop_latched and was and not tripped and self._trip_seen_since_loss and self.link_up:
            self._clear_latch()
            return True
        return False

    def link_lost(self, reason: str) -> None:
        """The link is down: latch the link stop (zero motor speed and disturbance until a reset).

        Parameters
        ----------
        reason : str
            Why the link was lost (shown in the output's ``reasons``).
        """
        self.link_up = False
        self.link_stop_latched = True
        self.link_stop_reason = reason
        self._trip_seen_since_loss = self.tripped

    def link_restored(self) -> None:
        """The link is up again; a link-stop latch stays set until a deliberate reset."""
        self.link_up = True

    def reset_link_stop(self) -> tuple[bool, str]:
        """The deliberate reset of the link-loss latch (operator's act).

        Returns
        -------
        tuple of (bool, str)
            Success and a message for the operator: refused (False) while the link is still down,
            True when the latch was cleared or none was set.
        """
        if not self.link_stop_latched:
            return True, "no link stop latched"
        if not self.link_up:
            return False, f"link is still down ({self.link_stop_reason}); reconnect the device first"
        reason = self.link_stop_reason
        self._clear_latch()
        return True, f"link stop cleared (was: {reason})"

    def _clear_latch(self) -> None:
        self.link_stop_latched = False
        self.link_stop_reason = ""
        self._trip_seen_since_loss = False

    # --- output -------------------------------------------------------------
    def output(self, now: float) -> GateOutput:
        """What the DACs get now: the motor command unless something holds it at zero, and the moment.

        Parameters
        ----------
        now : float
            Current time [s], on the clock of the commands' ``now``.

        Returns
        -------
        GateOutput
            Motor speed [rad/s] (zero unless enabled), roll moment [N·m] (zero when its stream is stale,
            the link is down or the link stop is latched), flags, the reasons and the frame's sequence.
        """
        reasons = []
        if not self.link_up:
            reasons.append("link down")
        if self.link_stop_latched:
            reasons.append(f"link stop latched ({self.link_stop_reason})")
        if self.tripped:
            reasons.append(f"safety tripped ({self.trip_reason})" if self.trip_reason else "safety tripped")
        if self.motor_time is None:
            reasons.append("no motor command yet")
        elif now - self.motor_time > self.command_timeout_s:
            reasons.append(f"command watchdog: no motor command for {now - self.motor_time:.3f} s")
        moment = self.moment_nm
        moment_stale = self.moment_time is None or now - self.moment_time > self.command_timeout_s
        if moment_stale or self.link_stop_latched or not self.link_up:
            moment = 0.0
        enabled = not reasons
        sequence = min(self.motor_seq, self.moment_seq) if self.pair_commands and not moment_stale \
            and self.motor_time is not None else self.motor_seq
        return GateOutput(motor_speed_rad_s=self.motor_rad_s if enabled else 0.0, roll_moment_nm=moment,
                          motor_enabled=enabled, stop=bool(reasons) and reasons != ["no motor command yet"],
                          reasons=tuple(reasons), sequence=sequence)
