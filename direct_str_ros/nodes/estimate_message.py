"""
The self-tuner's estimate as one ``std_msgs/Float64MultiArray``, its layout labelled.

The controller publishes it on ``~/parameters`` every tick; a bag of a run records the same
message, so that a reader of either finds the names in the layout: one dimension whose label
is the comma-separated names (``r0,r1,s0,s1,t0``), its size and stride their count.
"""

from typing import Sequence

from std_msgs.msg import Float64MultiArray, MultiArrayDimension


def estimate_message(names: Sequence[str]) -> Float64MultiArray:
    """
    Return an empty message whose layout names the values it will carry.

    :param names: the values' names, in order (e.g. ``('r0', 'r1', 's0', 's1', 't0')``)
    :return: the message; fill ``data`` with as many values as there are names
    :raises ValueError: if a name is empty or contains a comma (the label's separator)
    """
    for name in names:
        if not name or ',' in name:
            raise ValueError(f'estimate name {name!r}: must be non-empty, without a comma')
    message = Float64MultiArray()
    message.layout.dim = [MultiArrayDimension(label=','.join(names), size=len(names),
                                              stride=len(names))]
    return message


def estimate_names(message: Float64MultiArray) -> tuple[str, ...]:
    """
    Return the names a message's layout gives its values.

    :param message: a message as :func:`estimate_message` makes it
    :return: the names
    :raises ValueError: if the layout does not name exactly the values the message carries
    """
    if len(message.layout.dim) != 1:
        raise ValueError(f'estimate layout: expected one dimension, got '
                         f'{len(message.layout.dim)}')
    names = tuple(message.layout.dim[0].label.split(','))
    if len(names) != len(message.data) or message.layout.dim[0].size != len(names):
        raise ValueError(f'estimate layout: {len(names)} names '
                         f'({message.layout.dim[0].label!r}) for {len(message.data)} values')
    return names
