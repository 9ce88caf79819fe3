"""A Galil DMC-40x0 emulator on 127.0.0.1: the ASCII protocol over TCP, as the command reference
describes it (../reference/galil-dmc40x0-command-reference.txt), refusals included.

Replies: ':' accepted, ' value\\r\\n:' for queries, '?' refused with the code in TC1
("<code> <text>", cleared by reading). Refusals modelled (TC codes):
  1  unrecognized command
  6  AC/DC outside 1024..1073740800, JG/SP above the stepper maximum
  7  DC, PR/PA, SH, MO, MT, YB while the axis moves (DC only in jog mode)
  13 JG while the axis runs a position move
  20 BG with the motor off
  21 BG while the axis moves
  22 BG while a limit switch is active
  6  IP against the direction of the running position move
  7  DP while the axis moves
AC/DC are rounded down to a multiple of 1024. Motion: jogs ramp with AC/DC, PR/PA moves are
trapezoids (AC to SP, DC onto the target), ST decelerates with DC, AB stops at once. A stepper
(MT +-2, +-2.5) outputs its steps ``TD`` = the reference ``RP`` delayed by 3 KS samples (the
step smoothing), so ``_BG`` clears before ``_TD == _RP``; ``TP``/``TV`` read an encoder that only
exists where configured (``encoders``), else ``TP`` stays put while ``TD`` counts. A servo axis
(MT 1) follows RP exactly with TP. ``TS`` bits and ``SC`` stop codes follow the reference.
Position registers (TD, RP, TP, PA) are 32-bit: they wrap from 2,147,483,647 to
-2,147,483,648 ("Integer values range from -2,147,483,648 to 2,147,483,647"); relative moves
(PR, IP) run straight through a wrap. ``IP`` while a PR/PA move runs moves its target by the
increment (same direction only), at rest it is PR + BG; ``SP`` changes the speed of a running
move (down at DC). ``DP`` defines TD and RP of a stepper (not TP), at rest only. ``ST`` with an
axis stops that axis only; ``ST`` alone also stops the embedded program (``run_program``
models one the lab's MATLAB left jogging an axis). ``SB n``/``CB n`` set and clear outputs.
``MG`` prints a list of operands (_TDn, _RPn, _TPn, _TSn, _SCn, _BGn, @IN[n]). ``CW1`` sets the
MSB of unsolicited characters (``unsolicited`` sends an embedded program's MG text).
Test controls: drop the connections, go offline, trip a limit switch, an amplifier fault, a
digital input, turn the linkage by hand (only with the motor off: an energised axis holds).
"""
from __future__ import annotations

import re
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Optional

SUBSTEP = 0.001                 # integration step = the controller's servo sample (TM1000)
ACCEL_MIN, ACCEL_MAX = 1024, 1073740800
STEPPER_MAX = 6_000_000
SERVO_MAX = 22_000_000
I32 = 1 << 32


def wrap32(v: float) -> int:
    """A position as the controller's 32-bit register holds it."""
    return ((int(round(v)) + (1 << 31)) % I32) - (1 << 31)


class Refused(Exception):
    def __init__(self, code: int, text: str) -> None:
        super().__init__(text)
        self.code, self.text = code, text


TC_TEXT = {1: 'Unrecognized command', 6: 'Number out of range',
           7: 'Command not valid while running', 13: 'JG only valid when running in jog mode',
           20: 'Begin not valid with motor off', 21: 'Begin not valid while running',
           22: 'Begin not possible due to Limit Switch'}


@dataclass
class Axis:
    mt: float = 1.0
    ag: float = 1.0
    au: float = 0.0
    lc: float = 0.0
    ks: float = 2.0
    yb: float = 200.0
    ac: float = 256000.0
    dc: float = 256000.0
    sp: float = 25000.0
    jg: float = 25000.0
    rp: float = 0.0                 # reference position (profiler)
    vel: float = 0.0                # profiler velocity
    mode: str = ''                  # '' | 'jog' | 'pos'  (the last move set up)
    pr: float = 0.0
    pa: Optional[float] = None
    goal: Optional[float] = None    # target of a running position move
    jog_target: float = 0.0
    profiling: bool = False         # _BG
    stopping: bool = False
    servo: bool = False             # motor on (SH) / off (MO)
    sc: int = 1
    fwd_limit: bool = False         # active
    rev_limit: bool = False
    encoder: bool = False           # an encoder on TP (stepper); servos always have one
    enc_pos: float = 0.0
    hist: deque = field(default_factory=deque)    # (t, rp) for the step smoothing delay
    td_val: float = 0.0
    stopped_at: float = 0.0         # emulator time the profiler last came to rest
    by_hand: float = 0.0            # counts the linkage was turned by hand (motor off only)

    @property
    def stepper(self) -> bool:
        return abs(self.mt) >= 2

    @property
    def moving(self) -> bool:
        """TS bit 7 / MG _BG: the profiler runs."""
        return self.profiling

    def ts(self) -> int:
        v = 0
        if self.profiling:
            v |= 1 << 7
        if not self.servo:
            v |= 1 << 5
        if not self.fwd_limit:
            v |= 1 << 3
        if not self.rev_limit:
            v |= 1 << 2
        return v | 0b11      # home input high, latch not armed

    def td(self) -> float:
        return self.td_val if self.stepper else 0.0

    def tp(self) -> float:
        if not self.stepper:
            return self.rp
        return self.enc_pos     # moves only with an encoder fitted

    # -- motion ---------------------------------------------------------------------------
    def step(self, t: float, dt: float) -> None:
        if self.profiling:
            if self.goal is not None:
                self._step_position(dt)
            else:
                self._step_jog(dt)
            if not self.profiling:
                self.stopped_at = t
        delay = 3 * self.ks * SUBSTEP
        self.hist.append((t, self.rp))
        while len(self.hist) > 1 and self.hist[1][0] <= t - delay:
            self.hist.popleft()
        if self.stepper:
            td = self.hist[0][1] if self.hist[0][0] <= t - delay or delay == 0 else self.td_val
            if self.encoder:
                self.enc_pos += td - self.td_val
            self.td_val = td

    def _step_jog(self, dt: float) -> None:
        target = 0.0 if self.stopping else self.jog_target
        diff = target - self.vel
        speeding_up = abs(target) > abs(self.vel) and target * self.vel >= 0
        a = self.ac if speeding_up else self.dc
        dv = max(-a * dt, min(a * dt, diff))
        v0, self.vel = self.vel, self.vel + dv
        self.rp += 0.5 * (v0 + self.vel) * dt
        if self.stopping and self.vel == 0.0:
            self.profiling, self.stopping = False, False

    def _step_position(self, dt: float) -> None:
        remaining = self.goal - self.rp
        direction = 1.0 if remaining > 0 else -1.0
        speed = abs(self.vel)
        if self.stopping:
            speed = max(0.0, speed - self.dc * dt)
        elif speed * speed / (2 * self.dc) >= abs(remaining) - speed * dt:
            speed = max(self.dc * dt, speed - self.dc * dt)
        elif speed > self.sp:            # SP lowered during the move: down at DC
            speed = max(self.sp, speed - self.dc * dt)
        else:
            speed = min(self.sp, speed + self.ac * dt)
        move = speed * dt
        if not self.stopping and move >= abs(remaining):
            self.rp, self.vel, self.goal, self.profiling, self.sc = self.goal, 0.0, None, False, 1
            return
        self.rp += direction * move
        self.vel = direction * speed
        if self.stopping and speed == 0.0:
            self.goal, self.profiling, self.stopping, self.vel = None, False, False, 0.0


_ASSIGN = re.compile(r'^(AC|DC|JG|SP|PR|PA|IP|DP|MT|AG|AU|LC|KS|YB)([A-H])\s*=\s*(-?\d+(?:\.\d+)?)$')
_OUT = re.compile(r'^(SB|CB)\s*(\d+)$')
_ACT = re.compile(r'^(BG|ST|MO|SH|AB)\s*([A-H]*)$')
_TELL = re.compile(r'^(TP|TD|TV|RP|TS|SC)\s*([A-H])$')
_OPERAND = re.compile(r'^_(TD|RP|TP|TS|SC|BG|AC|DC|JG|SP|KS|MT)([A-H])$|^@IN\[(\d+)\]$')


class GalilEmulator:
    def __init__(self, encoders: str = '', motor_types: Optional[dict[str, float]] = None) -> None:
        self.serial_number = 40123
        self.axes = {a: Axis() for a in 'ABCD'}
        for a in encoders:
            self.axes[a].encoder = True
        for a, mt in (motor_types or {}).items():
            self.axes[a].mt = mt
        self.inputs: dict[int, int] = {}          # digital inputs (default 1: pulled up)
        self.outputs: dict[int, int] = {}         # digital outputs (SB/CB)
        self.output_log: list[tuple[float, int, int]] = []   # (time, output, level)
        self.program: Optional[tuple[str, float]] = None   # (axis, JG) an embedded program jogs
        self.commands: list[str] = []
        self.refusals: list[tuple[str, int]] = []
        self._err = 0
        self._cw_msb = False
        self._lock = threading.Lock()
        self._conns: list[socket.socket] = []
        self.offline = False
        self._t = time.monotonic()
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind(('127.0.0.1', 0))
        self._srv.listen(4)
        self.port = self._srv.getsockname()[1]
        self._stop = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    # -- test controls --------------------------------------------------------------------
    def sent(self, prefix: str = '') -> list[str]:
        with self._lock:
            return [c for c in self.commands if c.startswith(prefix)]

    def refused(self) -> list[tuple[str, int]]:
        with self._lock:
            return list(self.refusals)

    def axis(self, name: str) -> Axis:
        with self._lock:
            self._update()
            ax = self.axes[name]
            return Axis(**{k: v for k, v in vars(ax).items() if k != 'hist'})

    def set_position(self, axis: str, counts: int) -> None:
        """Define TD/RP of a resting axis (as DP does), e.g. near the 32-bit wrap."""
        with self._lock:
            self._update()
            self._define(self.axes[axis], counts)

    def run_program(self, axis: str, jg: float) -> None:
        """An embedded program (left running by the lab's MATLAB) that keeps the axis jogging:
        it begins the jog again whenever the axis stands; only ``ST`` alone stops it."""
        with self._lock:
            self.program = (axis, jg)

    def time(self) -> float:
        """The emulator's clock (time.monotonic of its last integration step)."""
        with self._lock:
            self._update()
            return self._t

    def clients(self) -> int:
        with self._lock:
            return len(self._conns)

    def turn_by_hand(self, axis: str, counts: float) -> bool:
        """Someone turns the linkage. An energised axis holds (a stepper at rest keeps its
        holding current, LC); with the motor off (MO: "useful for positioning the motors by
        hand") it turns, and a stepper's TD/RP do not see it (no encoder: a lost step); a fitted
        encoder's TP does. True if it turned."""
        with self._lock:
            self._update()
            a = self.axes[axis]
            if a.servo or a.profiling:
                return False
            a.by_hand += counts
            if a.stepper and a.encoder:
                a.enc_pos += counts
            return True

    def set_input(self, n: int, value: int) -> None:
        with self._lock:
            self.inputs[n] = int(value)

    def trip_limit(self, axis: str, forward: bool = True, active: bool = True) -> None:
        """A limit switch goes active (or clears): motion towards it decelerates (SC 2/3)."""
        with self._lock:
            self._update()
            a = self.axes[axis]
            if forward:
                a.fwd_limit = active
            else:
                a.rev_limit = active
            if active and a.profiling and ((a.vel >= 0) == forward):
                a.stopping, a.goal, a.sc = True, None, 2 if forward else 3
                a.jog_target = 0.0

    def amplifier_fault(self, axis: str) -> None:
        """The amplifier trips: the motor is off and stops at once (SC 15)."""
        with self._lock:
            self._update()
            a = self.axes[axis]
            a.profiling, a.stopping, a.goal, a.vel, a.servo, a.sc = False, False, None, 0.0, False, 15

    def unsolicited(self, text: str) -> None:
        """An embedded program's MG output, sent unasked to every client."""
        data = (text + '\r\n').encode('ascii')
        if self._cw_msb:
            data = bytes(b | 0x80 for b in data)
        with self._lock:
            conns = list(self._conns)
        for c in conns:
            try:
                c.sendall(data)
            except OSError:
                pass

    def drop_clients(self) -> None:
        """Close every client connection (a cable pulled, a switch reset); motion goes on."""
        with self._lock:
            conns, self._conns = self._conns, []
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            c.close()

    def close(self) -> None:
        self._stop.set()
        self.drop_clients()
        try:
            self._srv.shutdown(socket.SHUT_RDWR)   # wakes the blocked accept
        except OSError:
            pass
        self._srv.close()

    # -- protocol ---------------------------------------------------------------------------
    def _update(self) -> None:
        now = time.monotonic()
        while self._t + SUBSTEP <= now:
            self._t += SUBSTEP
            for ax in self.axes.values():
                ax.step(self._t, SUBSTEP)
            if self.program is not None:
                a = self.axes[self.program[0]]
                if not a.profiling and a.servo and not (a.fwd_limit or a.rev_limit):
                    a.jg, a.jog_target, a.mode = self.program[1], self.program[1], 'jog'
                    a.goal, a.profiling, a.stopping, a.sc = None, True, False, 0

    def _define(self, a: Axis, counts: float) -> None:
        a.rp = a.td_val = float(counts)
        a.hist.clear()
        a.hist.append((self._t, a.rp))

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._srv.accept()
            except OSError:
                return
            if self.offline:
                conn.close()
                continue
            with self._lock:
                self._conns.append(conn)
            threading.Thread(target=self._client, args=(conn,), daemon=True).start()

    def _client(self, conn: socket.socket) -> None:
        buf = b''
        with conn:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(4096)
                except OSError:
                    return
                if not chunk:
                    return
                buf += chunk
                while b'\r' in buf:
                    line, buf = buf.split(b'\r', 1)
                    for cmd in line.decode('ascii', 'replace').strip().split(';'):
                        if cmd.strip():
                            try:
                                conn.sendall(self._handle(cmd.strip()).encode('ascii'))
                            except OSError:
                                return

    def _handle(self, cmd: str) -> str:
        with self._lock:
            self.commands.append(cmd)
            self._update()
            if cmd == 'TC1':
                code, self._err = self._err, 0
                return f'{code} {TC_TEXT.get(code, "")}\r\n:' if code else '0\r\n:'
            try:
                return self._execute(cmd)
            except Refused as r:
                self._err = r.code
                self.refusals.append((cmd, r.code))
                return '?'

    def _execute(self, cmd: str) -> str:
        if cmd in ('CW1', 'CW2', 'CW 1', 'CW 2'):
            self._cw_msb = cmd.endswith('1')
            return ':'
        if m := _OUT.match(cmd):
            n, level = int(m.group(2)), int(m.group(1) == 'SB')
            self.outputs[n] = level
            self.output_log.append((self._t, n, level))
            return ':'
        if m := _ASSIGN.match(cmd):
            self._assign(m.group(1), self.axes[m.group(2)], float(m.group(3)))
            return ':'
        if m := _ACT.match(cmd):
            if m.group(1) == 'ST' and not m.group(2):
                self.program = None       # ST alone: program execution stops too
            for name in (m.group(2) or 'ABCD'):
                self._act(m.group(1), self.axes[name])
            return ':'
        if m := _TELL.match(cmd):
            return f' {self._operand(m.group(1), self.axes[m.group(2)]):.0f}\r\n:'
        if cmd.startswith('MG '):
            values = [self._mg_operand(op.strip()) for op in cmd[3:].split(',')]
            return ' ' + ' '.join(f'{v:.4f}' for v in values) + '\r\n:'
        raise Refused(1, 'Unrecognized command')

    def _mg_operand(self, op: str) -> float:
        if op == '_BN':            # the processor board's serial number (command reference: BN)
            return float(self.serial_number)
        m = _OPERAND.match(op)
        if not m:
            raise Refused(1, 'Unrecognized command')
        if m.group(3):
            return float(self.inputs.get(int(m.group(3)), 1))
        a = self.axes[m.group(2)]
        name = m.group(1)
        if name == 'BG':
            return 1.0 if a.profiling else 0.0
        if name in ('AC', 'DC', 'JG', 'SP', 'KS', 'MT'):
            return float(getattr(a, name.lower()))
        return self._operand(name, a)

    def _operand(self, name: str, a: Axis) -> float:
        if name == 'TP':
            return wrap32(a.tp())
        if name == 'TD':
            return wrap32(a.td())
        if name == 'RP':
            return wrap32(a.rp)
        if name == 'TV':
            return a.vel if (a.encoder or not a.stepper) else 0.0
        if name == 'TS':
            return a.ts()
        if name == 'SC':
            return a.sc
        raise Refused(1, 'Unrecognized command')

    def _assign(self, op: str, a: Axis, v: float) -> None:
        if op in ('AC', 'DC'):
            if not ACCEL_MIN <= v <= ACCEL_MAX:
                raise Refused(6, 'Number out of range')
            if op == 'DC' and a.profiling and a.goal is not None:
                raise Refused(7, 'Command not valid while running')   # DC: jog mode only
            setattr(a, op.lower(), float(int(v) // 1024 * 1024))
        elif op == 'JG':
            if abs(v) > (STEPPER_MAX if a.stepper else SERVO_MAX):
                raise Refused(6, 'Number out of range')
            if a.profiling and a.goal is not None:
                raise Refused(13, 'JG only valid when running in jog mode')
            a.jg, a.mode = v, 'jog'
            if a.profiling and not a.stopping:
                a.jog_target = v
        elif op == 'SP':
            if not 0 <= v <= (STEPPER_MAX if a.stepper else SERVO_MAX):
                raise Refused(6, 'Number out of range')
            a.sp = v
        elif op in ('PR', 'PA'):
            if a.profiling:
                raise Refused(7, 'Command not valid while running')
            a.mode = 'pos'
            # PA is a target in the 32-bit frame: the distance from the register's value
            a.pr, a.pa = (v, None) if op == 'PR' else (0.0, a.rp + (v - wrap32(a.rp)))
        elif op == 'IP':
            if a.profiling and a.goal is not None:
                if (v > 0) != (a.goal > a.rp) and v != 0:
                    raise Refused(6, 'Number out of range')   # must follow the move's direction
                a.goal += v
            elif a.profiling:                   # jog mode: an instant position step
                a.rp += v
            else:                               # at rest: PR n + BG
                a.mode, a.pr, a.pa = 'pos', v, None
                self._act('BG', a)
        elif op == 'DP':
            if a.profiling:
                raise Refused(7, 'Command not valid while running')
            self._define(a, v)
        elif op in ('MT', 'YB'):
            if a.profiling:
                raise Refused(7, 'Command not valid while running')
            if op == 'MT' and v not in (1, -1, 1.5, -1.5, 2, -2, 2.5, -2.5):
                raise Refused(6, 'Number out of range')
            setattr(a, op.lower(), v)
        elif op == 'KS':
            if not 0.25 <= v <= 64:
                raise Refused(6, 'Number out of range')
            a.ks = v
        else:                                   # AG, AU, LC
            setattr(a, op.lower(), v)

    def _act(self, op: str, a: Axis) -> None:
        if op in ('SH', 'MO'):
            if a.profiling:
                raise Refused(7, 'Command not valid while running')
            a.servo = op == 'SH'
            if op == 'SH':
                a.hist.clear()
                a.hist.append((self._t, a.rp))
        elif op == 'ST':
            if a.profiling:
                a.stopping = True
                a.sc = 4
        elif op == 'AB':
            a.profiling, a.stopping, a.goal, a.vel, a.sc = False, False, None, 0.0, 7
        elif op == 'BG':
            if not a.servo:
                raise Refused(20, 'Begin not valid with motor off')
            if a.profiling:
                raise Refused(21, 'Begin not valid while running')
            if a.fwd_limit or a.rev_limit:
                raise Refused(22, 'Begin not possible due to Limit Switch')
            if a.mode == 'pos':
                a.goal = a.pa if a.pa is not None else a.rp + a.pr
                if a.goal == a.rp:
                    a.goal = None
                    return
            elif a.mode == 'jog':
                a.jog_target = a.jg
            else:
                return
            a.profiling, a.stopping, a.sc = True, False, 0
