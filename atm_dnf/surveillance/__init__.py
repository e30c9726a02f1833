"""Surveillance: how each aircraft learns the state of the others.

Vocabulary (one name, one thing, inside this package):

* **report** (:class:`~atm_dnf.surveillance.codec.Report`): what one accepted
  MAVLink message says (a position message or an ATTITUDE), in SI units and
  the scenario frame.
* **state update** (:class:`~atm_dnf.surveillance.codec.StateUpdate`): the
  reports of one datagram about one sender, merged.
* **fleet broadcast** (:class:`~atm_dnf.surveillance.fleet_broadcast.FleetBroadcast`):
  the state updates of one broadcast instant of the fleet, as arrays (the
  fast path of unsigned, unjittered broadcasts).
* **report store** (:class:`~atm_dnf.surveillance.report_store.ReportStore`):
  the newest position and attitude report of every sender slot at every
  receiver; the only state MAVLink tracks come from. What the reports say of
  direction and speed is derived once per stored report; the track rows of a
  planner tick add only what depends on t (ages, expiry, dead reckoning:
  :mod:`~atm_dnf.surveillance.track_kernel`).
* **receiver** (:class:`~atm_dnf.surveillance.receiver.Receiver`): the one
  receive path (decode, signing check, report store update, counters,
  events) shared by every MAVLink surveillance.
* **track** (:class:`~atm_dnf.surveillance.tracks.Track`): what one receiver
  holds of one sender at one instant: position, orientation, speed, protected
  radius, age, valid.
* **track table** (:class:`~atm_dnf.surveillance.tracks.TrackTable`): every
  receiver's track of every sender at one instant, arrays of shape (N, N + G);
  what :meth:`Surveillance.tracks` returns and the planner's observations are
  cut from. :class:`~atm_dnf.surveillance.tracks.TruthTracks` stands for the
  perfect table of ideal surveillance without building it.
* **traffic log** (:class:`~atm_dnf.surveillance.traffic_log.TrafficLog`):
  every packet transmitted, in ``.tlog`` format (``traffic.tlog``).
* **heartbeat** (:mod:`~atm_dnf.surveillance.heartbeat`): the 1 Hz HEARTBEAT
  per aircraft that lets a ground station list it; in the traffic log only.
* **link statistics** (:class:`~atm_dnf.surveillance.tracks.LinkStatistics`):
  per aircraft, packets sent by it and delivered, dropped, rejected at it.

Not used here: "trajectory" (what a run logged, analysis) and "tracking error"
(how well an autopilot follows its reference, the flight models).

Implementations of :class:`~atm_dnf.surveillance.tracks.Surveillance`:
:class:`~atm_dnf.surveillance.tracks.IdealSurveillance` (tracks = truth),
:class:`~atm_dnf.surveillance.mavlink_surveillance.MavlinkSurveillance` (in
memory), :class:`~atm_dnf.transport.link.WorkerLink` (one aircraft of the UDP
transport) and :class:`~atm_dnf.surveillance.replay.TlogReplay` (a recorded
tlog). ``tests/test_surveillance_contract.py`` holds them all to one contract.
"""
