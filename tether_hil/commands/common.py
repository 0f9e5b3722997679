"""What the verbs share: options, output, progress and the checks of output paths."""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

from tether_rig.errors import ConfigError

EXIT_CHECK_FAILED = 1  # a replay check failed
EXIT_USAGE = 2  # bad input: the project's own errors (TetherHilError)
EXIT_FAILURE = 3  # a solver or plant failure, a node that died or hung
RUN_ORBITS = 10.0  # run's and simulate's default: ~15 s in lockstep, phi 10 deg to ~3 deg


def finite_float(text: str) -> float:
    """An option's float: any Python float syntax, finite."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not a finite number')
    return value


def bounded_int(low: int, high: Optional[int] = None) -> Callable[[str], int]:
    """An option's integer in ``low..high`` (no upper bound when ``high`` is None)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(
                f'{text!r} must be an integer >= {low}' if high is None
                else f'{text!r} must be an integer in {low}..{high}')
        return value
    return parse


positive_int = bounded_int(1)


def add_params_options(parser: argparse.ArgumentParser) -> None:
    """--params-file and --json, which every verb but ``bag`` takes."""
    parser.add_argument('--params-file', type=Path, default=None,
                        help='ROS 2 params file (default: the package\'s config/default.yaml)')
    parser.add_argument('--json', action='store_true', help='machine-readable output (JSON)')


def add_optimal_option(parser: argparse.ArgumentParser) -> None:
    """--optimal BOUND: the run's ratio_to_optimal (simulate, run, robustness)."""
    parser.add_argument('--optimal', default=None, metavar='BOUND',
                        help='the time-optimal bound of the case: orbits, or the bag folder of '
                             'tether-hil optimal --bag; the summary gives ratio_to_optimal')


def add_tuned_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--tuned', type=Path, default=None,
                        help='params file of the tuned law (from tether-hil tune)')


def add_engine_options(parser: argparse.ArgumentParser) -> None:
    """--jobs and --scheduler: where a batch verb's work runs (:mod:`.offline.engine`)."""
    parser.add_argument('--jobs', type=positive_int, default=None,
                        help='local worker processes (default: up to 2, the cores available; '
                             '1 runs in this process)')
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='address of a running dask.distributed scheduler to run on '
                             '(e.g. tcp://127.0.0.1:8786); --jobs is then unused')


def engine_settings(args: argparse.Namespace):
    """The :class:`tether_hil.offline.engine.EngineSettings` of --jobs and --scheduler."""
    import os

    from tether_hil.offline.engine import EngineSettings

    jobs = max(1, min(2, os.cpu_count() or 1)) if args.jobs is None else args.jobs
    return EngineSettings(jobs=jobs, scheduler=args.scheduler)


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples and paths as JSON types (a
    non-finite float as null)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, 'tolist'):  # numpy scalar or array
        return jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN or infinity
    return value


def json_text(result: Mapping[str, Any]) -> str:
    return json.dumps(jsonable(result), indent=2, sort_keys=True)


def print_json(result: Mapping[str, Any]) -> None:
    print(json_text(result))


def print_result(result: Mapping[str, Any], as_json: bool, title: str) -> None:
    """``result`` as JSON, or as a titled table of ``key  value`` lines."""
    if as_json:
        print_json(result)
        return
    print(title)
    width = max(len(k) for k in result)
    for key, value in jsonable(result).items():
        if isinstance(value, float):
            value = f'{value:.6g}'
        elif value is None:
            value = 'null'  # as in JSON, not Python's None
        elif isinstance(value, (list, dict)):
            value = json.dumps(value)
        print(f'  {key:<{width}}  {value}')


def warn(lines: Sequence[str]) -> None:
    for line in lines:
        print(f'tether-hil: warning: {line}', file=sys.stderr)


def say(command: str) -> Callable[[str], None]:
    """A report-line printer for long work: progress goes to stderr, results to stdout."""
    return lambda line: print(f'{command}: {line}', file=sys.stderr, flush=True)


def progress_for(command: str, unit: str = 'steps'):
    """A per-label progress callback factory for long batch and scalar runs (stderr)."""
    from tether_hil.present.progress import progress_line

    return lambda label: progress_line(f'{command}: {label}', unit=unit)


def default_params_file() -> Path:
    """config/default.yaml from the installed share directory, else from the source tree."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory('tether_hil')) / 'config' / 'default.yaml'
    except (PackageNotFoundError, OSError):  # not installed, or no ament index at all
        source = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
        if not source.is_file():
            raise ConfigError('tether_hil is not in the ament index (AMENT_PREFIX_PATH) and '
                              f'{source} does not exist: pass --params-file') from None
        return source


def config_label(path: Path) -> str:
    """How outputs name a params file: relative to the package's share folder or the source
    tree (``config/default.yaml``) when it lies in one, else relative to the current folder
    when below it, else as given: never the machine's path to the installed config."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    resolved = Path(path).resolve()
    roots = [Path(__file__).resolve().parents[2], Path.cwd()]
    try:
        roots.insert(0, Path(get_package_share_directory('tether_hil')).resolve())
    except (PackageNotFoundError, OSError, ValueError):
        pass
    for root in roots:
        if root != Path(root.anchor) and resolved.is_relative_to(root):
            return str(resolved.relative_to(root))
    return str(path)


def check_folder(folder: Path, what: str) -> None:
    """ConfigError unless files can be created in ``folder`` (probed, nothing left)."""
    if not folder.is_dir():
        raise ConfigError(f'{what}: folder {folder} does not exist'
                          if not folder.exists() else f'{what}: {folder} is not a folder')
    try:
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as err:
        raise ConfigError(f'{what}: cannot write in {folder} ({err.strerror})') from None


def check_output_file(path: Path, what: str, overwrite: Optional[bool] = None) -> None:
    """ConfigError unless ``path`` can be written, before the work that produces it.

    ``overwrite`` None: an existing file is replaced (figures); False: refused.
    """
    if path.is_dir():
        raise ConfigError(f'{what}: {path} is a folder, not a file')
    if path.exists() and overwrite is False:
        raise ConfigError(f'{what}: {path} exists; pass --overwrite to replace it')
    check_folder(path.parent, what)


def check_bag_target(directory: Path, overwrite: bool, what: str = '--bag') -> None:
    """ConfigError unless a bag may be written to ``directory`` (its parent must exist)."""
    from tether_hil.bag import check_target

    check_folder(directory.parent, what)
    check_target(directory, overwrite)
