"""The step join: the bookkeeping of every node that waits for several inputs of one step.

ROS-free (it holds whatever the node offers). A lockstep step k is stamped t_k on every topic;
a node computes it once the inputs of step k it needs are in, whatever their order of arrival.
The plant opens each step with its lead input (/joint_states), and two irregularities come
with it: it re-publishes a step whose command got lost (same stamp, the nodes answer it again,
identically), and a restarted plant starts again from step 0 (a time jump: everything buffered
belongs to the old run). ``StepJoin`` handles both, buffers one sample per input and step,
prunes what a completed step made obsolete, and keeps the answer of the last completed step.

What a node validates stays in the node: it offers only the samples it accepted. With
``keep='first'`` a second sample of an input for the same step is ignored (the first valid
one wins), with ``keep='last'`` (default) it replaces the first.
"""

KEEP = ('last', 'first')
READ_BEHIND = 10
"""A sample stamped more than this many steps before the last answered step is judged by its
stamp alone (``behind``): nothing it holds can matter any more, so a node need not read it (a
foreign flood of old samples costs a node its stamp, not a message to build)."""


class StepJoin:
    """Joins the inputs of each control step and remembers the answer of the last one.

    inputs: the input names (topics), the lead first: only the lead opens a new step, and
        only its repeat of the last completed step (a re-published step) or its going back in
        time (a restarted plant) count as such.
    compute(k, values): called when every ``required`` input of a step newer than the last
        completed one is there, again for every further input of that step and on
        ``retry(k)``; ``values`` maps every input to its sample of step k (None if missing).
        ``retry(k, required=...)`` computes with fewer inputs (a timeout).
        It answers the step with ``answer(k, ...)``, or returns without (not ready yet).
    publish(answer): publishes an answer (the first time and on every repeat).
    jump(k, last): called on a time jump from step ``last`` back to k, before every buffer
        is dropped (``reset``).
    required: the inputs a step cannot be computed without (default: all).
    keep: which sample of an input counts when a step has two (see the module docstring).
    """

    def __init__(self, inputs, compute, publish, *, jump=None, required=None, keep='last'):
        """Join ``inputs``; nothing is buffered and no step completed (``last_step`` -1)."""
        if keep not in KEEP:
            raise ValueError(f"keep must be one of {', '.join(KEEP)}, not {keep!r}")
        self.inputs = tuple(inputs)
        self.lead = self.inputs[0]
        self.required = self.inputs if required is None else tuple(required)
        if not set(self.required) <= set(self.inputs):
            raise ValueError(f'required inputs {self.required} are not all in {self.inputs}')
        self._compute = compute
        self._publish = publish
        self._jump = jump
        self._first = keep == 'first'
        self._buffers = {name: {} for name in self.inputs}
        self.last_step = -1
        self.newest = None  # the newest step the lead opened since the last time jump
        self.repeats = 0  # answers given again to a re-published step
        self.jumps = 0
        self._answer = None

    def offer(self, name, k, value):
        """Take the sample ``value`` of input ``name`` for step k."""
        if name == self.lead:
            if k < self.last_step:
                self.jumps += 1
                if self._jump is not None:
                    self._jump(k, self.last_step)
                self.reset()
            elif k == self.last_step:
                self.repeats += 1
                self._publish(self._answer)
                return
            if self.newest is None or k > self.newest:
                self.newest = k
        if k <= self.last_step:
            return  # a late sample of a step already answered
        buffer = self._buffers[name]
        if not (self._first and k in buffer):
            buffer[k] = value
        # A second sample of an open step (keep='first': ignored) still retries it: a
        # re-published step that was never answered (a lost answer of another input at the
        # real-time handshake) is computed again with what came since.
        self.retry(k)

    def retry(self, k, required=None):
        """Compute step k if it is still open and its required inputs are in.

        required: the inputs needed this time (default: ``self.required``), e.g. fewer after
        a timeout.
        """
        if k <= self.last_step:
            return
        buffers = self._buffers
        for name in self.required if required is None else required:
            if k not in buffers[name]:
                return
        self._compute(k, {name: buffers[name].get(k) for name in self.inputs})

    def answer(self, k, answer):
        """Complete step k with ``answer``: publish it, keep it for repeats, drop older samples."""
        self.last_step = k
        self._answer = answer
        self._publish(answer)
        for buffer in self._buffers.values():
            if len(buffer) > 1 or (buffer and min(buffer) < k):
                for old in [key for key in buffer if key < k]:
                    del buffer[old]

    def behind(self, k):
        """Return True when a sample stamped step k is more than ``READ_BEHIND`` steps old."""
        return k < self.last_step - READ_BEHIND

    def latest(self, name):
        """Return (step, sample) of the newest buffered sample of ``name``, or None."""
        buffer = self._buffers[name]
        if not buffer:
            return None
        k = max(buffer)
        return k, buffer[k]

    def reset(self):
        """Drop every buffer and the last answer: the next step starts a new run."""
        for buffer in self._buffers.values():
            buffer.clear()
        self.last_step = -1
        self.newest = None
        self._answer = None
