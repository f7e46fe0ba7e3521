"""Is a bag a complete record of its run? (no ROS)

A verdict such as "levitated: yes" is only true of a run if the bag holds all of it. This
module lists every way a bag can fall short, with counts:

* ``recorder_count_missing``: the recorder did not write its own count (it was killed and
  the bag recovered, or the bag is older than the count), so losses cannot be ruled out;
* ``lost``: messages of a rig topic the recorder never got (its publisher's sequence
  numbers skip them);
* ``before_first``: messages published before the recorder's first one of that topic (it
  matched late, or lost the start);
* ``several_writers``: more than one publisher on a rig topic (another process on the
  domain): its messages are in the bag, and its losses cannot be counted;
* ``topic_missing``: a topic every run of this plant publishes has no message;
* ``not_counted``: a rig topic with messages in the bag that the recorder's count does not
  cover (no sequence numbers came with them);
* ``ended_early``: the recorded samples (with those missed before the first) span less
  than the run's duration (a node failed, the run was interrupted, the recorder stopped);
  samples the plant never published (a simulated sensor dropout) do not count;
* ``simulator_overruns``: realtime simulation only: the simulator paused (its own tick was
  late by more than its overrun limit) and caught up; those stretches are void as a
  realtime result.

A bag with none of these is ``complete``. The summary prints INCOMPLETE with the counts
instead of "yes", and ``maglev run`` / ``maglev analyze`` exit with :data:`EXIT_INCOMPLETE`.
"""
from __future__ import annotations

from typing import Any

from maglev_msgs_py import contract as c

EXIT_INCOMPLETE = 3      # exit code of `maglev run` / `maglev analyze` for an incomplete bag

# every run's plant, observer and controller, and the simulator's truth (a topic only
# another plant side publishes is not asked of a run: contract.only_other_plants)
REQUIRED = (c.MEASUREMENT, c.STATE, c.COMMAND, c.TRUTH)


def _short(topic: str) -> str:
    return topic.rsplit('/', 1)[-1]


def check_record(context: dict[str, str], counts: dict[str, int],
                 recorder: dict[str, Any] | None, timing: dict[str, Any],
                 span_s: float | None = None) -> dict[str, Any]:
    """The record's completeness: ``{'complete': bool, 'problems': [...]}``.

    Parameters
    ----------
    context : dict
        The bag's run context (``plant``, ``mode``, ``duration_s``, ``rate_hz``).
    counts : dict
        Messages per topic in the bag (full topic names).
    recorder : dict or None
        The recorder's own count (:func:`maglev_tools.analysis.pipeline.recorder_losses`), by
        topic short name; None if the bag has none.
    timing : dict
        ``metrics['timing']`` (simulator overruns).
    span_s : float, optional
        Time from the first recorded sample to the end of the last [s]
        (``metrics['duration_s']``); None: not checked.

    Each problem is ``{'kind', 'topic' (or None), 'count', 'text'}``; see the module doc.
    """
    problems: list[dict[str, Any]] = []

    def add(kind: str, count: int, text: str, topic: str | None = None) -> None:
        problems.append({'kind': kind, 'topic': topic, 'count': int(count), 'text': text})

    by_short = {_short(t): n for t, n in counts.items() if not t.startswith(('/diag', '/par'))}
    rig = {t.name for t in c.RIG_TOPICS}
    if recorder is None:
        add('recorder_count_missing', 0, "the recorder's own count is missing (killed and "
            'recovered, or an older bag): losses cannot be ruled out')
    else:
        for topic, n in sorted(recorder.get('lost', {}).items()):
            if topic not in rig:
                continue
            if n is None:
                add('several_writers', 0, f'{topic}: more than one publisher (another process '
                    f'on the domain); its losses cannot be counted', topic)
            elif n:
                add('lost', n, f'{n} {topic} lost by the recorder', topic)
        for topic, n in sorted(recorder.get('before_first', {}).items()):
            if topic in rig and n:
                add('before_first', n, f'{n} {topic} published before the recorder\'s first',
                    topic)
        lost = recorder.get('lost', {})
        for topic in sorted(t for t in rig if by_short.get(t) and t not in lost):
            add('not_counted', by_short[topic], f'{by_short[topic]} {topic} not covered by the '
                f"recorder's count (no sequence numbers)", topic)
    absent = c.only_other_plants(context.get('plant', 'sim'))
    required = [t for t in REQUIRED if t.name not in absent]
    for t in required:
        if not by_short.get(t.name):
            add('topic_missing', 0, f'no {t.name} message in the bag', t.name)
    try:
        rate, planned = float(context['rate_hz']), float(context['duration_s'])
    except (KeyError, ValueError):
        rate = planned = None
    if rate and planned and span_s is not None:
        expected = round(planned * rate)
        early = (recorder or {}).get('before_first', {}).get(c.MEASUREMENT.name) or 0
        got = round(span_s * rate) + early
        if got < expected:
            add('ended_early', expected - got, f'the record ends {(expected - got) / rate:.3f} s '
                f'before the run\'s {planned:g} s ({expected - got} samples)', c.MEASUREMENT.name)
    if timing.get('simulator_overruns'):
        add('simulator_overruns', timing['simulator_overruns'],
            f'the simulator paused {timing["simulator_overruns"]} times (longest '
            f'{timing.get("simulator_overrun_longest_ms", 0):.1f} ms, tick@lag '
            f'{timing.get("simulator_overrun_at", "")}): void as a realtime result there')
    return {'complete': not problems, 'problems': problems}


def format_record(record: dict[str, Any]) -> str:
    """One summary line: 'record complete' or 'record INCOMPLETE: ...'."""
    if record['complete']:
        return '  record ............ complete (nothing lost, from the first sample to the end)'
    return '  record ............ INCOMPLETE: ' + '; '.join(p['text'] for p in record['problems'])
