"""The verified method: several templates per gesture propose candidates, and banded
DTW against the gesture's own epochs confirms or rejects each before it is declared.

Building, from each gesture's accepted epochs and the recordings' non-gesture stretches:

1. Clusters. A gesture's epochs are clustered by k-medoids on the correlation distance
   (1 - the best correlation over lags, as the quality report scores epochs); k from 1
   to K_MAX, clusters of at least MIN_CLUSTER epochs, by the silhouette
   (clustering.py). People perform a gesture in a few distinct ways (speeds, sizes,
   styles): one averaged template blurs them, one per cluster keeps each.
2. Templates. Each cluster is aligned and averaged by the original method; its
   threshold is loose (mean - 3 sd of its members' correlations, within
   THRESHOLD_BOUNDS), since the spotter is now asked for candidates only; its energy
   gate spans its members' window energies (10th to 90th percentile), widened by
   ENERGY_SLACK either way.
3. Exemplars. Every epoch, whole, as a DTW shape (dtw.shape: resampled to POINTS,
   demeaned, unit RMS). A candidate is compared over the gesture's 20th, 50th and 80th
   percentile epoch durations, each ending where the firing template's members
   typically end (their median tail after the template's window: the check waits for
   it) or a tenth of the median duration earlier.
4. Limits. Per gesture, the DTW distance a candidate must stay within: between the
   leave-one-out distances of its own epochs and those of negatives (the candidate
   stage run over the non-gesture stretches, and partial gestures: each epoch's span
   shifted by 40 and 60 % of its length), the threshold that passes the most of the
   first and the fewest of the second (Youden's J), never beyond LIMIT_CAP.
5. Non-gesture shapes. The query shapes of every candidate the stage proposes in the
   non-gesture stretches, and in the recordings the epochs come from wherever no
   accepted epoch explains it: outside every epoch's window (its start to
   replay.TOLERANCE_S after its end), or a candidate of another gesture than the
   epoch's checked before its end. These are the moves into a gesture, out of it and
   between them, which a recording's stretches clear of the epochs miss, and the start
   or middle of a long gesture taken for a short one. Nothing near a rejected epoch
   counts. At most NULL_KEPT, evenly spread.

Recognising, per sample: the spotter scores every template (its array path); each
gesture keeps its own candidate at the peak of its best qualifying template (threshold
and energy gate) for peak_hold samples, then is checked once the tail has passed:
confirmed when its nearest exemplar over the durations is within its limit, no other
gesture's exemplar is nearer, the motion is not the same motion going on, and a second
opinion agrees. Going on: the nearest window is within the gesture's limit of the window
of equal length just before it, at an energy within ONGOING_ENERGY of it either way.
Walking's steps are like that, and walking is rarely in a recording the set is built
from: on the bench's Wiimote set this check takes the false detections in 40 minutes
of non-gesture motion from 28 to 1 and costs no gesture. A gesture repeated with no
pause at all is taken for going on too (the own-gesture hold below already keeps one
performance from being declared twice). The second opinion is a ridge
classifier on MiniRocket features of the same shapes (ShapeClassifier) over the
gestures and a class of the set's non-gesture shapes, fitted from the exemplars, crops
of them and those shapes the first time the set is used in a process (a few tenths of a
second, then cached). It looks at all of the candidate's durations and ends: unless the
non-gesture class wins on every one, it names the gesture scoring highest on any, and
that must be the candidate's. It costs about 2 ms per confirmed candidate; on the
shared sets' streams it turns away most declarations on the moves around gestures and
many wrong names, for a few right ones (bench/bench_spotting.py). A set without
non-gesture shapes (built before them, or from no recordings) gets the classifier over
its gestures alone. A gesture is checked once per
half of its shortest template. When several are confirmed at once the nearest
(distance over limit) is declared; then every candidate is dropped and the spotter
holds off for the refractory period, and the declared gesture itself for its median
duration: one performance is declared once, however its end looks (a Circle that
toggles the mode must not toggle it back), as the original spotter holds off for its
template's length.

What it does not do: wait for a longer gesture that starts like a shorter one (a "hand
up" inside "hand up and down" is declared as soon as it is confirmed). Holding each
confirmation for such a longer explanation was tried and cost more in latency than it
gave (bench/bench_spotting.py).

The model travels as templates (Template.to_json); the verification data is in each
template's meta: its members' exemplars, tail and energy gate, the gesture's limit and
durations.

This module is the method's public face; the work is in three: verified_model.py (the
model, its second opinion and its templates), verified_build.py (building) and
verified_spotter.py (recognising).
"""

from server.recognition.verified_build import (
    NULL_KEPT,
    build_verified,
    correlation_distance,
)
from server.recognition.verified_model import (
    CROPS,
    METHOD,
    NULL,
    POINTS,
    RADIUS,
    GestureModel,
    ShapeClassifier,
    VerifiedModel,
)
from server.recognition.verified_spotter import Confirmation, VerifiedSpotter

__all__ = [
    "CROPS",
    "METHOD",
    "NULL",
    "NULL_KEPT",
    "POINTS",
    "RADIUS",
    "Confirmation",
    "GestureModel",
    "ShapeClassifier",
    "VerifiedModel",
    "VerifiedSpotter",
    "build_verified",
    "correlation_distance",
]
