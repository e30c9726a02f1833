"""The radio channel between the aircraft: who hears which broadcast, and when.

Where it sits: at every broadcast instant :class:`MavlinkSurveillance` asks
:meth:`ChannelModel.sender_noise` for the senders' navigation errors and
:meth:`ChannelModel.fate` for the fate of every sender -> receiver link.

Model (all settings from :class:`atm_dnf.scenario.model.SurveillanceSettings`):

* **Noise is drawn per sender**, before encoding: a sender's navigation
  solution is wrong by ``N(0, position_noise_m^2)`` per NED axis and
  ``N(0, velocity_noise_mps^2)`` per axis, and every receiver decodes the
  same (noisy, then quantised) bytes, as with a real ADS-B transmitter.
* **Loss per link** (sender j -> receiver i), per broadcast: an independent
  drop with probability ``drop_prob``, and a two-state Gilbert-Elliott chain
  per link (``burst``): at every broadcast the link first moves good -> bad
  with ``p_good_to_bad`` or bad -> good with ``p_bad_to_good``, then, in the
  bad state, drops with ``drop_prob_bad``. Both packets of a datagram share
  its fate.
* **Range**: a link longer than ``range_m`` (true positions at the send
  time) delivers nothing.
* **Latency**: ``latency_s + jitter_s * U[0, 1)`` per link and datagram.
* A ``link_mask[j, i] = False`` blocks the link outright (studies and the
  decentralisation tests).
* **Intruders** (:meth:`ChannelModel.intruder_delay_s`): every listening
  aircraft hears them after ``latency_s``, never lost, never out of range.

Common random numbers: every broadcast draws the same arrays (shape (N, 3)
noise, (N, N) uniforms) whatever the settings and whoever is active, from
independent streams (noise, loss, burst, jitter) of a generator seeded with
``scenario.simulation.seed``. Changing one setting therefore leaves the other
draws unchanged, and one aircraft's state never changes another's draws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from atm_dnf.scenario.model import SurveillanceSettings
from atm_dnf.state import BoolArray, FloatArray

SURVEILLANCE_STREAM = 0x4D41564C  # spawn key of the surveillance generators ("MAVL")

# Link outcome codes (LinkFate.code)
DELIVERED, LOST, OUT_OF_RANGE, BLOCKED, NOT_LISTENING = 0, 1, 2, 3, 4


@njit(cache=True)
def link_codes(
    u_loss: FloatArray,
    drop_prob: float,
    burst_drop: BoolArray,
    out_of_range: BoolArray,
    link_mask: BoolArray,
    sending: BoolArray,
    listening: BoolArray,
    code_out: np.ndarray,
) -> None:
    """The fate code of every link, shape (N, N), the later rule winning: lost
    (``u_loss < drop_prob`` or a burst drop), out of range, blocked, not listening
    (sender silent, receiver deaf, or the sender itself).

    Parameters
    ----------
    u_loss : ndarray, shape (N, N)
        Uniform draws of the independent loss.
    drop_prob : float
        Independent loss probability.
    burst_drop, out_of_range, link_mask : ndarray of bool, shape (N, N)
        Burst loss this instant; beyond range; False where a link is blocked.
    sending, listening : ndarray of bool, shape (N,)
    code_out : ndarray of int8, shape (N, N)
        Set to the codes.
    """
    n = u_loss.shape[0]
    for j in range(n):
        for i in range(n):
            c = DELIVERED
            if u_loss[j, i] < drop_prob or burst_drop[j, i]:
                c = LOST
            if out_of_range[j, i]:
                c = OUT_OF_RANGE
            if not link_mask[j, i]:
                c = BLOCKED
            if i == j or not (sending[j] and listening[i]):
                c = NOT_LISTENING
            code_out[j, i] = c


@dataclass(frozen=True)
class LinkFate:
    """Outcome of one broadcast instant for every link ``[sender, receiver]``.

    Attributes
    ----------
    code : ndarray of int, shape (N, N)
        DELIVERED, LOST, OUT_OF_RANGE, BLOCKED or NOT_LISTENING (sender or
        receiver inactive, or the diagonal).
    delay_s : ndarray, shape (N, N)
        Latency of delivered links [s].
    """

    code: np.ndarray
    delay_s: FloatArray

    @property
    def delivered(self) -> BoolArray:
        """Mask of delivered links, shape (N, N)."""
        return np.asarray(self.code == DELIVERED)


class ChannelModel:
    """Loss, latency, range and navigation noise for N aircraft.

    Parameters
    ----------
    settings : SurveillanceSettings
        Channel settings.
    n_agents : int
        Number of aircraft N.
    seed : int
        ``scenario.simulation.seed``.
    link_mask : ndarray of bool, shape (N, N), optional
        ``[j, i]`` False blocks every message from j to i.
    """

    def __init__(
        self,
        settings: SurveillanceSettings,
        n_agents: int,
        seed: int,
        link_mask: BoolArray | None = None,
    ) -> None:
        self.settings = settings
        self.n_agents = n_agents
        root = np.random.SeedSequence(entropy=seed, spawn_key=(SURVEILLANCE_STREAM,))
        noise, loss, burst, jitter = root.spawn(4)
        self._noise_rng = np.random.default_rng(noise)
        self._loss_rng = np.random.default_rng(loss)
        self._burst_rng = np.random.default_rng(burst)
        self._jitter_rng = np.random.default_rng(jitter)
        self._bad = np.zeros((n_agents, n_agents), dtype=bool)
        self._no_link = np.zeros((n_agents, n_agents), dtype=bool)  # read by link_codes only
        if link_mask is None:
            link_mask = np.ones((n_agents, n_agents), dtype=bool)
        link_mask = np.asarray(link_mask, dtype=bool)
        if link_mask.shape != (n_agents, n_agents):
            raise ValueError(
                f"link_mask: expected shape {(n_agents, n_agents)}, got {link_mask.shape}"
            )
        self.link_mask = link_mask.copy()

    @property
    def burst_state(self) -> BoolArray:
        """Gilbert-Elliott state of every link, True = bad, shape (N, N) (a copy)."""
        return self._bad.copy()

    def sender_noise(self) -> tuple[FloatArray, FloatArray]:
        """Navigation errors of all N senders at one broadcast.

        Returns
        -------
        position_error_m, velocity_error_mps : ndarray, shape (N, 3)
        """
        z = self._noise_rng.standard_normal((2, self.n_agents, 3))
        s = self.settings
        return s.position_noise_m * z[0], s.velocity_noise_mps * z[1]

    def intruder_delay_s(self) -> float:
        """Delay of an intruder's datagram to every listening aircraft [s].

        An intruder is a worst-case attacker with a strong transmitter: no
        loss, no range limit, no jitter, only the channel's ``latency_s``
        (no random draw, so the fleet's draws are the same with or without
        intruders).
        """
        return float(self.settings.latency_s)

    def fate(self, position_m: FloatArray, sending: BoolArray, listening: BoolArray) -> LinkFate:
        """Fate of every link at one broadcast instant.

        Parameters
        ----------
        position_m : ndarray, shape (N, 3)
            True positions at the send time, NED [m] (range check).
        sending : ndarray of bool, shape (N,)
            Which aircraft broadcast now.
        listening : ndarray of bool, shape (N,)
            Which aircraft receive.
        """
        n = self.n_agents
        s = self.settings
        u_loss = self._loss_rng.random((n, n))
        u_burst = self._burst_rng.random((2, n, n))
        u_jitter = self._jitter_rng.random((n, n))
        burst = s.burst
        if burst is not None:
            to_bad = ~self._bad & (u_burst[0] < burst.p_good_to_bad)
            to_good = self._bad & (u_burst[0] < burst.p_bad_to_good)
            self._bad = (self._bad | to_bad) & ~to_good
            burst_drop = self._bad & (u_burst[1] < burst.drop_prob_bad)
        else:
            burst_drop = self._no_link
        out_of_range = self._no_link
        if np.isfinite(s.range_m):
            d = np.linalg.norm(position_m[:, None, :] - position_m[None, :, :], axis=-1)
            out_of_range = d > s.range_m
        code = np.empty((n, n), dtype=np.int8)
        link_codes(
            u_loss,
            s.drop_prob,
            burst_drop,
            out_of_range,
            self.link_mask,
            sending,
            listening,
            code,
        )
        delay = s.latency_s + s.jitter_s * u_jitter
        return LinkFate(code, delay)
