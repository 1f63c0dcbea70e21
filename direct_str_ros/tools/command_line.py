"""
Argument types for the command-line tools: numbers checked at the boundary, with the rule.

Each returns an ``argparse`` type; a bad value makes argparse exit with code 2 and a message
naming the value and the rule.
"""

import argparse
import math
from typing import Callable, Optional


def real(above: Optional[float] = None, at_least: Optional[float] = None,
         at_most: Optional[float] = None) -> Callable[[str], float]:
    """
    Return an argparse type for a finite number within bounds.

    :param above: the number must be greater than this
    :param at_least: the number must be at least this
    :param at_most: the number must be at most this
    :return: the type
    """
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f'{text!r} must be a finite number')
        if above is not None and value <= above:
            raise argparse.ArgumentTypeError(f'{text!r} must be a finite number > {above:g}')
        if at_least is not None and value < at_least:
            raise argparse.ArgumentTypeError(
                f'{text!r} must be a finite number >= {at_least:g}')
        if at_most is not None and value > at_most:
            raise argparse.ArgumentTypeError(f'{text!r} must be <= {at_most:g}')
        return value
    return parse


def whole(at_least: int, at_most: Optional[int] = None) -> Callable[[str], int]:
    """
    Return an argparse type for a whole number of at least ``at_least``.

    :param at_least: the smallest value accepted
    :param at_most: the largest value accepted (None: no bound)
    :return: the type
    """
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a whole number') from None
        if value < at_least:
            raise argparse.ArgumentTypeError(f'{text!r} must be >= {at_least}')
        if at_most is not None and value > at_most:
            raise argparse.ArgumentTypeError(f'{text!r} must be <= {at_most}')
        return value
    return parse
