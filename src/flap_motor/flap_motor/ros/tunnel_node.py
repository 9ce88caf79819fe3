"""tunnel_node: the wind tunnel fan (backend sim | manual).

/tunnel/set_wind_speed (flap_msgs/SetWindSpeed) accepts or refuses at once; /tunnel/state
(flap_msgs/TunnelState, QoS STATE) at state_rate_hz; /tunnel/confirm (std_srvs/Trigger): the
operator of a ``manual`` tunnel confirms the fan has reached the requested speed.
"""
from __future__ import annotations

import time

from flap_msgs.msg import TunnelState
from flap_msgs.srv import SetWindSpeed
from rclpy.node import Node
from std_srvs.srv import Trigger

from flap_common import topics
from flap_common.ros import qos
from flap_common.ros.diagnostics import OK, WARN, DiagnosticsPublisher
from flap_common.ros.main import run
from flap_common.ros.params import ParameterError, declare
from flap_common.timeutil import ns_to_sec_nanosec
from flap_motor.limits import LimitError, TunnelLimits
from flap_motor.tunnel import ManualTunnel, SimTunnel, air_density


class TunnelNode(Node):
    def __init__(self) -> None:
        super().__init__('tunnel_node')
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        self.backend_name = d('backend', 'sim', 'tunnel fan: sim (first-order spin-up) | manual '
                              '(operator sets the fan, confirms via /tunnel/confirm)',
                              choices=('sim', 'manual'))
        max_u = d('max_wind_speed_mps', 6.0, 'highest freestream speed accepted [m/s]', range=(0.1, 6.0))
        tau = d('sim.tau_s', 2.0, 'sim fan spin-up time constant [s]', range=(0.01, 120.0))
        band = d('at_setpoint_band_mps', 0.05, 'speed within this of the setpoint counts as '
                 'at_setpoint [m/s]', range=(0.001, 1.0))
        self.temperature_k = d('temperature_k', 293.15, 'air temperature [K]', range=(200.0, 350.0))
        self.pressure_pa = d('pressure_pa', 101325.0, 'static pressure [Pa]', range=(50000.0, 120000.0))
        self.shutdown_s = d('shutdown_timeout_s', 5.0, 'longest wait for the sim fan to spin '
                            'down on shutdown [s]', range=(0.0, 60.0))
        rate = d('state_rate_hz', 20.0, f'{topics.TUNNEL_STATE} publish rate [Hz]', range=(1.0, 200.0))
        try:
            self.limits = TunnelLimits(max_wind_speed_mps=max_u)
            self.rho = air_density(self.temperature_k, self.pressure_pa)
        except (LimitError, ValueError) as exc:
            raise ParameterError(f'tunnel_node: {exc}') from exc
        now = self._now_ns()
        self.tunnel = SimTunnel(now, tau, band) if self.backend_name == 'sim' else ManualTunnel()
        self.pub = self.create_publisher(TunnelState, topics.TUNNEL_STATE, qos.STATE)
        self.diag = DiagnosticsPublisher(self, hardware_id=f'tunnel-{self.backend_name}')
        self.create_service(SetWindSpeed, topics.TUNNEL_SET_WIND, self._on_set)
        self.create_service(Trigger, topics.TUNNEL_CONFIRM, self._on_confirm)
        self.create_timer(1.0 / rate, self._tick)
        self.create_timer(1.0, self._diagnostics)
        self.get_logger().info(f'tunnel_node ready: backend {self.backend_name}, rho = '
                               f'{self.rho:.4f} kg/m^3 (T = {self.temperature_k} K, p = {self.pressure_pa} Pa)')

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_set(self, req, resp):
        try:
            u = self.limits.check_wind_speed(req.wind_speed_mps)
        except LimitError as exc:
            resp.success, resp.message = False, str(exc)
            self.get_logger().warn(f'set_wind_speed refused: {exc}')
            return resp
        self.tunnel.command(self._now_ns(), u)
        resp.success = True
        if isinstance(self.tunnel, ManualTunnel) and self.tunnel.pending:
            resp.message = self.tunnel.prompt()
            self.get_logger().warn(resp.message)
        else:
            resp.message = f'wind speed setpoint {u} m/s'
            self.get_logger().info(resp.message)
        return resp

    def _on_confirm(self, _req, resp):
        try:
            resp.message = self.tunnel.confirm(self._now_ns())
            resp.success = True
        except RuntimeError as exc:
            resp.success, resp.message = False, str(exc)
        self.get_logger().info(f'confirm: {resp.message}')
        return resp

    def _tick(self) -> None:
        t = self._now_ns()
        r = self.tunnel.read(t)
        msg = TunnelState(wind_speed_mps=r.wind_speed_mps, air_density_kgpm3=self.rho,
                          wind_speed_setpoint_mps=r.setpoint_mps, temperature_k=self.temperature_k,
                          pressure_pa=self.pressure_pa, at_setpoint=r.at_setpoint)
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(t)
        msg.header.frame_id = 'tunnel'
        self.pub.publish(msg)
        self._last = r

    def _diagnostics(self) -> None:
        r = self.tunnel.read(self._now_ns())
        level, text = (WARN, 'waiting for the operator: ' + self.tunnel.prompt()) \
            if r.waiting_for_operator else (OK, 'at setpoint' if r.at_setpoint else 'changing speed')
        self.diag.publish('tunnel fan', level, text, {
            'backend': self.backend_name, 'wind_speed_mps': f'{r.wind_speed_mps:.3f}',
            'setpoint_mps': f'{r.setpoint_mps:.3f}', 'air_density_kgpm3': f'{self.rho:.4f}'})

    def safe_shutdown(self, executor) -> None:
        """The sim fan ramps down (state keeps publishing); a manual tunnel asks the operator."""
        if isinstance(self.tunnel, ManualTunnel):
            if self.tunnel.setpoint > 0:
                self.get_logger().warn('shutdown: OPERATOR, switch the tunnel fan off')
            return
        self.tunnel.command(self._now_ns(), 0.0)
        self.get_logger().info('shutdown: ramping the fan down')
        deadline = time.monotonic() + self.shutdown_s
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if self.tunnel.read(self._now_ns()).at_setpoint:
                break
        self.get_logger().info(f'shutdown: fan at {self.tunnel.speed(self._now_ns()):.3f} m/s')


def main(args=None) -> int:
    return run(TunnelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
