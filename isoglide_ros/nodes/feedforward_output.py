"""The one way a node of the package turns a state into a ``joint_feedforward`` command.

The dynamics node (setpoints from any planner) and the trajectory node with
``publish_feedforward`` (its own exact setpoints) both publish through FeedforwardOutput:
the same model (isoglide_ros.planning.feedforward.state_command: model terms, friction, the drives'
ratings), the same refusals and clipping, the same counts on /diagnostics.

With a transmission (doc/drives.md) the same command also goes out on ``motor_feedforward``
(the motor side: angle k q, speed k qd, torque T) and, with ``publish_cia402_offsets``, on
``cia402_offsets`` (the drive's integers: velocity 0x60B1, effort 0x60B2), each stamped as
its joint_feedforward message, from the one state_command call.
"""

from sensor_msgs.msg import JointState

from isoglide_ros.model.transmission import state_offsets

from isoglide_ros.errors import (
    DriveLimitError, ImplausibleStateError, IsoglideError, OutOfReachError, ParameterError,
    SingularityError)
from isoglide_ros.constants import AXES, NS_PER_S
from isoglide_ros.nodes.convert import pick_joints
from isoglide_ros.planning.acceleration_estimator import AccelerationEstimator
from isoglide_ros.planning.feedforward import state_command
from isoglide_ros.io.cdr import JointStateWriter
from isoglide_ros.nodes.lifecycle import publisher
from isoglide_ros.reasons import FLAG_REASONS as FLAGS, REFUSE_REASONS, Reason


# the output's counter keys: the refusals and flags of reasons.py, and the saturation per axis
FLAG_REASONS = FLAGS + tuple(f'force_saturated_{a}' for a in AXES)
COUNTER_KEYS = REFUSE_REASONS + FLAG_REASONS
MOTOR_TOPIC = 'motor_feedforward'    # with a transmission: the motor side of the command
OFFSETS_TOPIC = 'cia402_offsets'     # and, asked for, the drive's CiA 402 integers


class FeedforwardOutput:
    """Publishes joint_feedforward (JointState: the setpoint's stamp, joint_names order,
    position and velocity copied, effort = the drive forces [N]) for states.

    `model` (an isoglide_ros.planning.feedforward.Feedforward) is swapped as a whole between two
    messages; `last_state` is the last state given a force (for retune checks).
    """

    def __init__(self, node, topic, qos, model, counters, qos_overriding_options=None,
                 offsets=False):
        self.model = model
        self.last_state = None
        self._counters = counters
        self._pub = publisher(node, JointState, topic, qos,
                                          qos_overriding_options=qos_overriding_options)
        self._writer = JointStateWriter(model.params.joint_names)
        self._writer_names = model.params.joint_names
        # the motor side: made at start for a robot with transmissions (check() refuses a
        # robot that adds or removes them while the node runs)
        self.geared = model.params.transmissions is not None
        self._motor = self._offsets = None
        if self.geared:
            self._motor = node.create_publisher(JointState, MOTOR_TOPIC, qos)
            if offsets:
                self._offsets = node.create_publisher(JointState, OFFSETS_TOPIC, qos)

    def send(self, stamp, q, qd, qdd):
        """Publish the command of one state (lists of 3 floats) stamped `stamp` [ns] (its
        planned time); whether it got a force. The message is written as the bytes DDS
        carries (nodes.cdr): rclpy's message object and serializer cost more than the model.


        Refused (nothing published, counted, logged as an error): a velocity beyond a
        drive's rating, an implausible acceleration, a pose out of reach or in the
        singularity margin, a force that overflows. Clipped to the force limit and flagged:
        a force beyond a drive's rating.
        """
        model = self.model
        try:
            force, saturated = state_command(model, q, qd, qdd)
        except DriveLimitError as error:
            return self._refuse(Reason.VELOCITY_OVER_LIMIT, error)
        except ImplausibleStateError as error:
            return self._refuse(Reason.ACCELERATION_IMPLAUSIBLE, error)
        except OutOfReachError as error:
            return self._refuse(Reason.OUT_OF_REACH, error)
        except SingularityError as error:
            return self._refuse(Reason.SINGULARITY, error)
        except IsoglideError as error:
            return self._refuse(Reason.MODEL_ERROR, error)
        if saturated:
            self._saturated(q, saturated, force)
        names = model.params.joint_names
        if names is not self._writer_names:   # the robot's joint names changed
            self._writer, self._writer_names = JointStateWriter(names), names
        sec, nanosec = divmod(stamp, NS_PER_S)
        self._pub.publish(self._writer.write(sec, nanosec, q, qd, force))
        drives = model.params.transmissions
        if self._motor is not None and drives is not None:
            k = [d.k for d in drives]
            torque = [force[j] / k[j] for j in range(3)]     # effort = k T (state_command)
            self._motor.publish(self._writer.write(
                sec, nanosec, [k[j] * q[j] for j in range(3)],
                [k[j] * qd[j] for j in range(3)], torque))
            if self._offsets is not None:
                self._offsets.publish(offsets_message(names, sec, nanosec,
                                                      *state_offsets(drives, torque, qd)))
        self.last_state = (q, qd, qdd)
        return True

    def warm_up(self, reader=None):
        """Run a command's whole path once without publishing: the first setpoint pays for
        numpy's and the model's first calls (tens of ms), and those queued behind it
        meanwhile would be stale. `reader`: the JointStateReader of the input, if any."""
        names = self.model.params.joint_names
        q, zero = (0.7, 0.8, 0.9), (0.0, 0.0, 0.0)   # the paper's P1
        raw = self._writer.write(1, 0, q, zero, zero)
        if reader is not None:
            fields = reader.fields(raw)
            pick_joints(fields[2], (('position', fields[3]), ('velocity', fields[4])), names)
        AccelerationEstimator(1.0).update(1, list(zero))
        try:
            state_command(self.model, list(q), list(zero), list(zero))
        except IsoglideError:   # a robot on which P1 is out of reach: warm enough
            pass

    def check(self, model):
        """Raise ParameterError if the last state would get no force under `model`, or if
        `model` adds or removes the transmissions (the motor topics are made at start)."""
        self.check_geared(model.params)
        if self.last_state is None:
            return
        q, qd, qdd = self.last_state
        try:
            state_command(model, q, qd, qdd)
        except IsoglideError as error:
            raise ParameterError(f'the last setpoint q={text(q)} would get no force under '
                                 f'the new robot: {error}') from None

    def check_geared(self, params):
        """Refuse (ParameterError) a robot that adds or removes transmissions: the motor
        topics were made, or not, at start."""
        if (params.transmissions is not None) != self.geared:
            raise ParameterError('transmission.lead: a transmission cannot be added or '
                                 'removed while the node runs (its motor_feedforward is made '
                                 'at start): restart the node with the new file')

    def _refuse(self, reason, error):
        self._counters.problem(reason, f'no force for this setpoint: {error}', error=True)
        return False

    def _saturated(self, q, axes, force):
        for j in axes:
            self._counters.count(f'force_saturated_{AXES[j]}')
        limits = ', '.join(f'axis {AXES[j]} at {force[j]:+g} N' for j in axes)
        rating = ('force_limit' if self.model.params.transmissions is None else
                  'force_limit or the motor\'s peak_torque')
        self._counters.problem(Reason.FORCE_SATURATED, 'effort clipped to the drive\'s '
                               f'{rating} ({limits}) at q={text(q)}: the model needs more '
                               'than the drive can give')

    def diagnostics(self):
        """The output's counts and model, as /diagnostics values."""
        total, model = self._counters.total, self.model
        params = model.params
        return {
            **{f'refused {r}': total[r] for r in REFUSE_REASONS},
            'force_saturated': total['force_saturated'],
            **{f'force_saturated axis {a}': total[f'force_saturated_{a}'] for a in AXES},
            'model terms': model.terms,
            'model revision': model.revision,
            'model': (f'joints {", ".join(params.joint_names)}; platform '
                      f'{params.platform.mass} kg; gravity {list(params.gravity)} m/s^2; '
                      f'singularity margin {params.singularity_margin}'),
            'force limits [N]': list(params.force_limits),
            'velocity limits [m/s]': list(params.velocity_limits),
            **({} if params.transmissions is None else {
                'motor peak torques [N*m]': [d.peak for d in params.transmissions],
                'transmissions k [rad/m]': [round(d.k, 6) for d in params.transmissions]}),
            'implausible beyond [N]': list(model.implausible_forces),
            'max_acceleration [m/s^2]': f'{model.max_acceleration:g}' if model.max_acceleration
            else 'none',
        }


def offsets_message(names, sec, nanosec, torque, velocity):
    """cia402_offsets as a JointState (doc/drives.md): velocity = the velocity offsets
    (0x60B1, the drive's unit), effort = the torque offsets (0x60B2, per mille of the
    rated torque), integers as floats; position empty."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int(nanosec)
    msg.name = list(names)
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(t) for t in torque]
    return msg


def text(q):
    return '(' + ', '.join(f'{float(v):.6g}' for v in q) + ')'
