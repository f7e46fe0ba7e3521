"""The plant-side feedback gain on its way to the board (no ROS, no sockets): what the
hardware driver sends in protocol version 3's feedback frame, when it sends it again, and
what it reports (docs/io-protocol.md, "Feedback frame")."""
from __future__ import annotations

from .horizon_feedback import HorizonFeedback
from .protocol import FEEDBACK, FeedbackFrame, encode_feedback

RESEND_SAMPLES = 100   # samples between feedback frames until the board reports it holds one


class BoardFeedback:
    """The driver's side of the board's feedback gain.

    Parameters
    ----------
    gain : list of 12 float
        The ``horizon_feedback_gain`` parameter (all 0: none is sent).
    period, limit : float
        The loop period [s] and the command limit [V] (to check the gain as the board will).
    """

    def __init__(self, gain, period: float, limit: float) -> None:
        on = HorizonFeedback.from_parameter(gain, period, limit) is not None   # raises if bad
        self.gain: tuple[float, ...] | None = tuple(float(g) for g in gain) if on else None
        self.sent = 0                       # feedback frames sent

    def frame(self, seq: int) -> bytes | None:
        """The frame to send now with the sender's sequence number (None: no gain)."""
        if self.gain is None:
            return None
        self.sent += 1
        return encode_feedback(FeedbackFrame(seq, self.gain))

    def resend_due(self, status: int, samples: int) -> bool:
        """True when the board's status (a measurement frame's) still lacks the gain and
        another ``RESEND_SAMPLES`` samples went by."""
        return self.gain is not None and not status & FEEDBACK and samples % RESEND_SAMPLES == 0

    def state(self, status: int) -> str:
        """For the diagnostics: on (the board holds it), not yet taken, or off."""
        return 'on' if status & FEEDBACK else ('off' if self.gain is None else 'not yet taken')
