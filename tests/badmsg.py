"""Messages off the contract, for the tests of the conversions (test_contract, test_wire)."""
import math

from sensor_msgs.msg import JointState


def mutate(msg: JointState, how: str) -> None:
    """Break (or, for no_names/velocity, merely vary) ``msg`` in place."""
    if how == 'nan':
        msg.position[0] = math.nan
    elif how == 'inf':
        msg.position[-1] = -math.inf
    elif how == 'short':
        msg.position = list(msg.position)[:-1]
    elif how == 'names':
        msg.name = ['x'] * len(msg.name)
    elif how == 'no_names':          # allowed by the contract: positions in channel order
        msg.name = []
    elif how == 'velocity':          # ignored, as by from_msg
        msg.velocity = [1.0] * len(msg.position)
    elif how == 'frame':
        msg.header.frame_id = 'elsewhere'
