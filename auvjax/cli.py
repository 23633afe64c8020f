"""Command lines over the config dataclasses: a YAML preset, then flags without prefixes.

`parse_config(EvalConfig, argv)` reads `--config PRESET.yaml` (if given) onto the dataclass
with `config.read_yaml` (as `config.load_yaml` does), uses it as tyro's defaults, and lets every
field, nested ones included, be overridden by a flag named after the field alone (`--task`,
`--max-thrust`): the field names of the nested configs are unique, so no prefixes are needed.
`--help` shows every field's docstring and the preset's values as defaults. Bad input exits with code 2
and a short message. A config with an `env` takes its vehicle's defaults (`--vehicle`, else the
preset's or the base's `env.vehicle`; `auvjax.config.with_vehicle_defaults`) under all of those.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, NoReturn, TypeVar

import tyro

from auvjax.config import (
    ConfigError,
    TrainConfig,
    from_dict,
    merge_nested,
    read_yaml,
    renamed_flags,
    resumable_fields,
    to_dict,
    with_vehicle_defaults,
)
from auvjax.files import checkpoints

ConfigT = TypeVar("ConfigT")
METADATA_KEYS = ("test_models", "thesis")  # study keys train.py ignores (they change no training)


@dataclasses.dataclass(frozen=True)
class WithPreset(Generic[ConfigT]):
    """A config and the YAML preset its defaults came from."""

    settings: ConfigT
    config: str | None = None
    """YAML preset loaded first (field-for-field onto the config, unknown keys are an error); flags override it."""


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a one-line error to stderr and exit with `code` (no traceback)."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(code)


INTERRUPTED = 130  # a command stopped by Ctrl-C (the shell's 128 + SIGINT)
BROKEN_PIPE = 141  # a command whose reader closed its stdout (the shell's 128 + SIGPIPE)
_IGNORED_CTRL_C: list[bool] = []  # Ctrl-Cs whose KeyboardInterrupt Python ignored (see run_script)


def _keep_ignored_ctrl_c(hook: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """sys.unraisablehook that keeps an ignored KeyboardInterrupt for raise_ignored_ctrl_c, the rest to `hook`."""
    def unraisable(report: Any) -> None:
        if isinstance(report.exc_value, KeyboardInterrupt):
            _IGNORED_CTRL_C.append(True)
        else:
            hook(report)
    return unraisable


def raise_ignored_ctrl_c() -> None:
    """Raise the KeyboardInterrupt of a Ctrl-C that Python ignored since run_script started, if there was one.

    Python raises a Ctrl-C's KeyboardInterrupt in whatever Python code runs next; when that is a
    garbage-collector callback (jax's `_xla_gc_callback`, during a compile) or a `__del__`, Python
    prints "Exception ignored" and goes on, and the Ctrl-C is lost: a fresh-clone CI run saw train.py,
    interrupted mid-compile, train to its end and exit 0. Long commands call this where they would
    start work a Ctrl-C should have stopped (train.py: after the compile, before the chunk loop).
    """
    if _IGNORED_CTRL_C:
        _IGNORED_CTRL_C.clear()
        raise KeyboardInterrupt


def run_script(main: Callable[[], int], stopped: str = "stopped (Ctrl-C)") -> NoReturn:
    """`python SCRIPT.py`: exit with main()'s code; a Ctrl-C that reaches here prints `stopped` as one line.

    A script's main handles the Ctrl-C it expects (train.py's chunk loop stops at a checkpoint);
    one anywhere else (during a compile, say) reaches here instead of ending in a traceback. An
    interrupted process leaves with os._exit after flushing its streams: after a KeyboardInterrupt
    inside an XLA compile, the interpreter's teardown crashed the CPU client with SIGSEGV in every
    try here (train.py interrupted 15, 20 and 25 s after its start, mid-compile, 2 AMD EPYC cores).
    Nothing is lost by skipping the teardown: every file auvjax writes is written atomically and a
    checkpoint is complete before main returns (the run lock is the kernel's, dropped at exit).
    A reader that closes the pipe early (`train.py --help | head`) ends the command quietly with the
    shell's code for SIGPIPE rather than a BrokenPipeError traceback. A Ctrl-C whose KeyboardInterrupt
    Python ignores (raise_ignored_ctrl_c) is kept, not printed, for the command to raise.
    """
    sys.unraisablehook = _keep_ignored_ctrl_c(sys.unraisablehook)
    try:
        code = main()
    except KeyboardInterrupt:
        print(stopped, file=sys.stderr)
        code = INTERRUPTED
    except BrokenPipeError:
        # Python's own advice (the signal module's docs, "Note on SIGPIPE"): point stdout at devnull so the
        # interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = BROKEN_PIPE
    if code == INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def _pre_parsed(argv: Sequence[str], prog: str | None) -> argparse.Namespace:
    """The flags read before tyro's parse: `--config` (the preset) and `--vehicle` (whose defaults go under it)."""
    pre = argparse.ArgumentParser(prog=prog, add_help=False)
    pre.add_argument("--config", default=None)
    pre.add_argument("--vehicle", default=None)
    known, _ = pre.parse_known_args(list(argv))
    return known


def layered_config(cls: type, base: Mapping[str, Any], preset: Mapping[str, Any],
                   vehicle_flag: str | None) -> dict[str, Any]:
    """The preset over `base`, both over the defaults of the vehicle named (`--vehicle`, else their `env.vehicle`).

    The one layering of a `cls` config before its flags: the command lines and `auvjax.train_config` use it.
    """
    data = merge_nested(base, preset)
    if vehicle_flag is not None and "env" in {field.name for field in dataclasses.fields(cls)}:
        data = merge_nested(data, {"env": {"vehicle": vehicle_flag}})  # the flag sets it again, after the preset
    return with_vehicle_defaults(cls, data)


def _config_error_in_chain(error: BaseException | None) -> ConfigError | None:
    while error is not None:
        if isinstance(error, ConfigError):
            return error
        error = error.__cause__ or error.__context__
    return None


def parse_config(cls: type[ConfigT], argv: Sequence[str] | None = None, prog: str | None = None,
                 description: str | None = None, base: Mapping[str, Any] | None = None) -> ConfigT:
    """Parse `argv` (default sys.argv[1:]) into a `cls` instance: `base`, `--config` preset, then flags.

    `base` (a partial config as a dict, e.g. a training run's env) gives defaults under the preset.
    A ConfigError (unknown preset key, invalid value) prints `error: <message>` and exits 2;
    malformed flags get tyro's own message, also with exit code 2.
    """
    argv = renamed_flags(list(sys.argv[1:] if argv is None else argv))
    pre = _pre_parsed(argv, prog)
    path = pre.config
    try:
        data = read_yaml(path) if path is not None else {}
        if cls is TrainConfig:  # a study preset's test_models and thesis block change no training
            data = without_metadata(data)
        preset = from_dict(cls, layered_config(cls, base or {}, data, pre.vehicle), where=path or "config")
    except ConfigError as error:
        fail(str(error))
    except OSError as error:
        fail(f"cannot read preset {path}: {error}".replace("\n", " "))
    except TypeError as error:  # a preset value of the wrong type, caught by a comparison in a check
        fail(f"invalid value in preset {path}: {error}")
    default = WithPreset(settings=preset, config=path)
    options = dict(default=default, args=argv, prog=prog, description=description,
                   config=(tyro.conf.OmitArgPrefixes,))
    try:
        # Quiet first pass: a ConfigError raised while tyro builds the config becomes one line
        # (tyro draws its own box for those even with console_outputs=False, hence the redirect).
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            return tyro.cli(WithPreset[cls], console_outputs=False, **options).settings  # type: ignore
    except SystemExit as exit_:
        config_error = _config_error_in_chain(exit_)
        if config_error is not None:
            fail(str(config_error))
    if "-h" in argv or "--help" in argv:  # help: parse again with tyro's console output (it prints and exits)
        return tyro.cli(WithPreset[cls], **options).settings  # type: ignore
    # A malformed flag: tyro's message, drawn in a box, as one line.
    box = io.StringIO()
    try:
        with contextlib.redirect_stderr(box), contextlib.redirect_stdout(box):
            return tyro.cli(WithPreset[cls], **options).settings  # type: ignore
    except SystemExit:
        fail(_one_line(box.getvalue()))


_BOX_CHARACTERS = str.maketrans("", "", "│╭╮╰╯─┃━┏┓┗┛")


def _one_line(box: str) -> str:
    """tyro's boxed error message as one line: the first section of its body, the help pointer dropped."""
    lines = [line.translate(_BOX_CHARACTERS).strip() for line in box.splitlines()]
    sections: list[list[str]] = [[]]
    for line in lines[1:]:
        if line and set(line) <= {"-", "="}:  # a rule between sections (plain-text rendering)
            sections.append([])
        elif line and not line.startswith("For full helptext"):
            sections[-1].append(line)
    body = next((section for section in sections if section), [])
    return " ".join(body) or (lines[0] if lines else "invalid command line")


def without_metadata(data: Mapping[str, Any]) -> dict[str, Any]:
    """A preset's mapping without the study keys train.py ignores (`test_models`, `thesis`)."""
    return {key: value for key, value in data.items() if key not in METADATA_KEYS}


def parse_train_config(argv: Sequence[str] | None = None, description: str | None = None) -> TrainConfig:
    """TrainConfig of a command line; with --resume the run's stored config is the base the flags override."""
    config = parse_config(TrainConfig, argv, prog="train.py", description=description)
    if not config.resume or not os.path.isdir(config.out_dir) or not checkpoints.list_models(config.out_dir):
        return config
    stored = checkpoints.load_config(config.out_dir)
    resumed = parse_config(TrainConfig, argv, prog="train.py", description=description, base=to_dict(stored))
    check_resume_config(stored, resumed)
    return resumed


def check_resume_config(stored: TrainConfig, config: TrainConfig) -> None:
    """Raise ConfigError naming every field (other than `resumable_fields()`) that differs from the stored run."""
    def flat(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in data.items():
            out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
        return out

    resumable = resumable_fields()
    old, new = flat(to_dict(stored)), flat(to_dict(config))
    changed = [f"{name} ({old[name]!r} -> {new[name]!r})" for name in old
               if name not in resumable and old[name] != new[name]]
    if changed:
        raise ConfigError(f"--resume cannot change the run's config: {', '.join(changed)}; only "
                          f"{', '.join(resumable[:2])} may change")
