"""Transports for MAVLink surveillance beyond the in-memory default.

``surveillance.transport = "udp"``: one OS process per aircraft on loopback
(:mod:`atm_dnf.transport.coordinator` starts and clocks them,
:mod:`atm_dnf.transport.aircraft_process` is one aircraft, :mod:`atm_dnf.transport.link`
its radio).
"""
