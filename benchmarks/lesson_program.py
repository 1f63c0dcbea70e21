"""
The benchmark compared with the lesson's own Python program, read from the lesson's text.

Not part of the installed package: it reads the lesson (``--lesson FILE``, else the text in
``../shared/seed`` that holds ``Chapter13_Lesson1.py``), executes the program's code cut out
of it, and hands its RK4 loop to the package's ``benchmark`` as the reference program of the
``core`` section. Every other option goes to ``benchmark``::

    python benchmarks/lesson_program.py --lesson LESSON.txt --markdown benchmark.md
"""

import argparse
from pathlib import Path
import sys
import tempfile
import types
from typing import Callable, Optional

from direct_str_ros.tools import benchmark
import numpy as np


def find_lesson(path: Optional[Path]) -> Optional[Path]:
    """
    Return the lesson's text file: ``path``, else one found in ``../shared/seed``.

    :param path: the file given on the command line, or None
    :return: the file, or None if there is none
    """
    if path is not None:
        return path
    for candidate in sorted((Path.cwd().parent / 'shared' / 'seed').glob('*.txt')):
        if 'Chapter13_Lesson1.py' in candidate.read_text(errors='replace'):
            return candidate
    return None


def lesson_program(path: Path) -> Callable[[], np.ndarray]:
    """
    Load the lesson's Python program from its text and return its integration loop.

    The loop is the program's ``main()`` up to the results (the CSV and the plot are left
    out): ``rk4_step`` over ``Configuration``'s 40 s at 2 ms, the program's own functions.

    :param path: the lesson's text
    :return: a function running the loop and returning the final state
    """
    text = path.read_text(errors='replace')
    start = text.index('# Chapter13_Lesson1.py')
    end = text.index('\n12. C++ Implementation', start)
    import matplotlib
    matplotlib.use('Agg')
    # A module of its own (its dataclass looks itself up in sys.modules); its main() is
    # not run, since __name__ is not '__main__'.
    module = types.ModuleType('chapter13_lesson1')
    sys.modules[module.__name__] = module
    exec(compile(text[start:end], str(path), 'exec'), module.__dict__)  # noqa: S102
    namespace = module.__dict__

    def run() -> np.ndarray:
        cfg = namespace['Configuration']()
        grid = np.arange(0.0, cfg.final_time + cfg.step, cfg.step)
        state = np.zeros((grid.size, 4), dtype=float)
        for k in range(grid.size - 1):
            state[k + 1] = namespace['rk4_step'](grid[k], state[k], cfg)
        return state[-1]

    return run


def lesson_command(path: Path, directory: Path) -> list[str]:
    """
    Write the lesson's whole program to a file and return the command that runs it.

    :param path: the lesson's text
    :param directory: where the program file goes
    :return: ``[python, file]``
    """
    text = path.read_text(errors='replace')
    start = text.index('# Chapter13_Lesson1.py')
    end = text.index('\n12. C++ Implementation', start)
    program = directory / 'chapter13_lesson1.py'
    program.write_text(text[start:end], encoding='utf-8')
    return [sys.executable, str(program)]


def main(args: Optional[list[str]] = None) -> int:
    """
    Run ``benchmark`` with the lesson's program as the core section's reference.

    :param args: command-line arguments (``sys.argv[1:]`` when None)
    :return: the exit code: 2 if the lesson's text was named but is missing
    """
    parser = argparse.ArgumentParser(
        prog='lesson_program.py', add_help=False,
        description="benchmark, compared with the lesson's own program")
    parser.add_argument('--lesson', type=Path)
    options, rest = parser.parse_known_args(sys.argv[1:] if args is None else args)
    if options.lesson is not None and not options.lesson.is_file():
        print(f'benchmark: error: --lesson {options.lesson}: no such file', file=sys.stderr)
        return 2
    lesson = find_lesson(options.lesson)
    reference = command = None
    with tempfile.TemporaryDirectory(prefix='lesson_program_') as directory:
        if lesson is not None:
            reference = (f"the lesson's program ({lesson.name}), its RK4 loop",
                         lesson_program(lesson))
            command = lesson_command(lesson, Path(directory))
        else:
            print("benchmark: the lesson's text was not found; comparing with its method",
                  file=sys.stderr)
        return benchmark.main(rest, reference=reference, reference_command=command)


if __name__ == '__main__':
    sys.exit(main())
