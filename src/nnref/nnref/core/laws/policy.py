"""A learned policy as a compensator law (methods 'action' and 'policy'), and its observation.

The action of a policy is the reference correction phi = (phi_p, phi_f) itself, in the
compensator's units (phi_p [m] shifts the desired y, phi_f [m/s] the velocity of the x
reference: ``velocity_channel``), and it goes the compensator's own way: the envelope, the
divergence guard and its fallback, the reference rewrite (eq. 10; ``ReferenceCompensator``).

- ``ActionLaw`` (method 'action') returns the correction it was last given (``command``): the
  law of the Gymnasium environment (``nnref.gym``), whose agent commands it every step. In a
  node nobody commands it, and phi stays 0.
- ``PolicyLaw`` (method 'policy') is that law with a saved policy commanding it: every step it
  builds the observation of its sample (``observe``) and commands what the policy computes
  from it. The file (``policy.path``) is read strictly (``nnref.core.state_files``) and checked
  here (``Policy.from_state``).

So a policy acts in the environment and in the graph through the same function of the same
sample, and a lockstep graph with method 'policy' reproduces the environment's rollout.

The observation (``OBSERVATION``: name, scale, what): an invertible affine map of the sample
(errors against the raw reference instead of the measured values, where the controller's
errors are), each feature divided by its scale, then the last action over the envelope bound
(``last_action``). Every feature is clipped to +-``OBSERVATION_LIMIT`` (a non-finite one
becomes 0 or the limit), so a faulty reading cannot drive a policy anywhere.
"""

from dataclasses import dataclass

import numpy as np

from nnref.core.laws.base import check_format, Law, numbers
from nnref.core.schema import check, param
from nnref.core.state_files import read_state, StateFileError, write_state

WALL_ESTIMATE_CENTRE = 0.5
"""x [m] the raw x reference is centred on: the nominal wall."""
OBSERVATION = (
    ('x_error', 0.01, 'raw x - measured x [m]'),
    ('y_error', 0.005, 'raw y - measured y [m]'),
    ('vx_error', 0.05, 'raw vx - measured vx [m/s]'),
    ('vy_error', 0.05, 'raw vy - measured vy [m/s]'),
    ('force_error', 5.0, 'F_d - measured F_x in contact, 0 in free space [N]'),
    ('raw_x', 0.01, 'raw x - 0.5 m [m]'),
    ('raw_y', 0.1, 'raw y [m]'),
    ('raw_vx', 0.2, 'raw vx [m/s]'),
    ('raw_vy', 0.2, 'raw vy [m/s]'),
    ('raw_ax', 0.5, 'raw ax [m/s^2]'),
    ('raw_ay', 0.5, 'raw ay [m/s^2]'),
    ('desired_force', 20.0, 'F_d [N]'),
    ('force', 20.0, 'measured F_x [N]'),
    ('contact', 1.0, "the controller's contact decision (1 in contact, else 0)"),
)
"""(name, scale, what) of each observed feature: the observation is what / scale."""
LAST_ACTION = (('last_phi_p', 'phi_p of the last step / its envelope bound'),
               ('last_phi_f', 'phi_f of the last step / its envelope bound'))
"""The two features appended with ``last_action``."""
OBSERVATION_LIMIT = 10.0
"""Every feature is clipped to [-limit, limit]."""
POLICY_FORMAT = 'nnref-policy-1'
POLICY_KEYS = ('format', 'observation', 'last_action', 'layers', 'action_scale',
               'description')


def observation_names(last_action):
    """Return the names of the observed features (with the last action's two, if asked)."""
    return tuple(name for name, _, _ in OBSERVATION) + (
        tuple(name for name, _ in LAST_ACTION) if last_action else ())


_SCALES = tuple(scale for _, scale, _ in OBSERVATION)


def observe(sample, last_action, bounds):
    """Return the observation of a ``Sample`` (float64 array, ``OBSERVATION`` order).

    last_action: the (phi_p, phi_f) of the last step, appended over ``bounds`` (the
    envelope's ``max_correction``), or None for an observation without it.
    """
    r = sample.raw
    force_error = sample.f_d - sample.fx if sample.contact else 0.0
    values = (r.x - sample.x, r.y - sample.y, r.vx - sample.vx, r.vy - sample.vy,
              force_error, r.x - WALL_ESTIMATE_CENTRE, r.y, r.vx, r.vy, r.ax, r.ay,
              sample.f_d, sample.fx, 1.0 if sample.contact else 0.0)
    features = [v / s for v, s in zip(values, _SCALES)]
    if last_action is not None:
        features += [a / b for a, b in zip(last_action, bounds)]
    limit = OBSERVATION_LIMIT
    return np.array([min(max(v, -limit), limit) if v == v else 0.0 for v in features],
                    dtype=np.float64)


class Policy:
    """A small MLP in numpy: tanh hidden layers, an output squashed to +-action_scale.

    a = action_scale * tanh(W_L h_{L-1} + b_L), h_i = tanh(W_i h_{i-1} + b_i), h_0 = the
    observation; one layer is a linear policy (squashed). layers: [(W, b), ...] of float64
    arrays; last_action: whether its observation has the last action.
    """

    def __init__(self, layers, action_scale, last_action=True, description=''):
        """Keep the layers (checked: shapes chain from the observation to two outputs)."""
        self.layers = [(np.array(w, dtype=np.float64), np.array(b, dtype=np.float64))
                       for w, b in layers]
        self.action_scale = np.array(action_scale, dtype=np.float64)
        self.last_action = bool(last_action)
        self.description = description
        width = len(observation_names(self.last_action))
        for i, (w, b) in enumerate(self.layers):
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(f'layers[{i}]: weights {w.shape} and bias {b.shape} do not '
                                 f'take {width} inputs')
            width = w.shape[0]
        if not self.layers or width != 2 or self.action_scale.shape != (2,):
            raise ValueError('a policy needs at least one layer and two outputs (phi_p, phi_f)')

    @property
    def sizes(self):
        """Return the layer widths from the observation to the two outputs."""
        return [self.layers[0][0].shape[1]] + [w.shape[0] for w, _ in self.layers]

    def act(self, observation):
        """Return the action (phi_p, phi_f) as a float64 array."""
        h = observation
        for w, b in self.layers[:-1]:
            h = np.tanh(w @ h + b)
        w, b = self.layers[-1]
        return self.action_scale * np.tanh(w @ h + b)

    def parameters(self):
        """Return every weight and bias as one flat vector (a learner's search space)."""
        return np.concatenate([np.concatenate([w.ravel(), b]) for w, b in self.layers])

    def with_parameters(self, theta):
        """Return a policy of the same shape with the flat parameters ``theta``."""
        layers, at = [], 0
        for w, b in self.layers:
            n = w.size
            layers.append((np.reshape(theta[at:at + n], w.shape), theta[at + n:at + n + b.size]))
            at += n + b.size
        return Policy(layers, self.action_scale, self.last_action, self.description)

    @classmethod
    def zeros(cls, hidden=(), action_scale=(0.05, 0.1), last_action=True, description=''):
        """Return the policy of zero weights (it commands phi = 0) with hidden widths."""
        sizes = [len(observation_names(last_action)), *hidden, 2]
        return cls([(np.zeros((o, i)), np.zeros(o)) for i, o in zip(sizes, sizes[1:])],
                   action_scale, last_action, description)

    def state(self):
        """Return the policy as a JSON object (format ``nnref-policy-1``)."""
        return {'format': POLICY_FORMAT,
                'observation': list(observation_names(self.last_action)),
                'last_action': self.last_action,
                'layers': [{'weights': w.tolist(), 'bias': b.tolist()} for w, b in self.layers],
                'action_scale': self.action_scale.tolist(),
                'description': self.description}

    @classmethod
    def from_state(cls, state):
        """Return the policy of a JSON object from ``state``; ValueError (one line) if bad."""
        check_format(state, POLICY_FORMAT, POLICY_KEYS)
        last_action = state['last_action']
        if not isinstance(last_action, bool):
            raise ValueError("'last_action' must be true or false")
        expected = list(observation_names(last_action))
        if state['observation'] != expected:
            raise ValueError(f"'observation' must list the features {', '.join(expected)} "
                             '(a policy for another observation)')
        if not isinstance(state['description'], str):
            raise ValueError("'description' must be a string")
        raw = state['layers']
        if not isinstance(raw, list) or not raw:
            raise ValueError("'layers' must be a non-empty list of {weights, bias}")
        layers, width = [], len(expected)
        for i, layer in enumerate(raw):
            where = f'layers[{i}]'
            if not isinstance(layer, dict) or set(layer) != {'weights', 'bias'}:
                raise ValueError(f'{where} must be an object with weights and bias')
            rows = layer['weights']
            count = len(rows) if isinstance(rows, list) else 0
            if count == 0:
                raise ValueError(f'{where}.weights must be a non-empty list of rows')
            layers.append((numbers(rows, (count, width), f'{where}.weights'),
                           numbers(layer['bias'], (count,), f'{where}.bias')))
            width = count
        scale = numbers(state['action_scale'], (2,), 'action_scale')
        if min(scale) <= 0.0:
            raise ValueError('action_scale must be positive')
        return cls(layers, scale, last_action, state['description'])


def load_policy(path):
    """Return the ``Policy`` of a file; StateFileError (one line naming the file) if bad."""
    try:
        return Policy.from_state(read_state(path))
    except StateFileError:
        raise
    except ValueError as exc:
        raise StateFileError(f'policy in {path}: {exc}') from None


def save_policy(path, policy):
    """Write ``policy`` to ``path`` atomically (``nnref.core.state_files.write_state``)."""
    write_state(path, policy.state())


@dataclass(frozen=True)
class PolicyConfig:
    """The saved policy of method 'policy' (parameter policy.path)."""

    path: str = param('', "policy file (nnref-policy-1 JSON) of method 'policy'")

    def __post_init__(self):
        """Validate the options."""
        check(self)


class ActionLaw(Law):
    """phi = the correction last given to ``command`` (0 until then): an agent's action."""

    velocity_channel = True

    def __init__(self, config, scale=1.0):
        """Start with phi = 0 and no last action."""
        super().__init__(config, scale)
        self.action = self.last_action = (0.0, 0.0)

    def command(self, action):
        """Set the correction (phi_p, phi_f) the next steps return."""
        self.action = (float(action[0]), float(action[1]))

    def step(self, sample, learn):
        """Return the commanded correction (it becomes the last action)."""
        self.last_action = self.action
        return self.action


class PolicyLaw(ActionLaw):
    """phi = the saved policy of its observation of every sample (module docstring)."""

    SECTIONS = {'policy': PolicyConfig}

    def __init__(self, config, scale=1.0):
        """Load the policy file ``config.policy.path``; ValueError (one line) if bad."""
        super().__init__(config, scale)
        if not config.policy.path:
            raise ValueError("method 'policy' needs a policy file (parameter policy.path)")
        policy = load_policy(config.policy.path)
        bounds = config.envelope.max_correction
        if any(s > b for s, b in zip(policy.action_scale, bounds)):
            raise ValueError(f'policy action_scale {policy.action_scale.tolist()} exceeds the '
                             f'envelope bounds {list(bounds)}')
        self.policy, self.bounds = policy, bounds

    def reset(self, scale=1.0):
        """Start again (phi = 0, no last action) with the same policy."""
        self.scale, self.action, self.last_action = scale, (0.0, 0.0), (0.0, 0.0)

    def step(self, sample, learn):
        """Command the policy's action for this sample; return it."""
        last = self.last_action if self.policy.last_action else None
        self.command(self.policy.act(observe(sample, last, self.bounds)))
        return super().step(sample, learn)
