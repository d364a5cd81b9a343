"""What every command shares: one-line error reporting and the exit codes.

Exit codes (see polyshade.errors): 0 success; 1 a file that cannot be read, rendered or written;
2 a bad option or scene value (click's own usage errors exit 2 as well). Errors are one line on
stderr, never a traceback. Heavy modules are imported inside the commands so `--help` is instant.
"""
import contextlib
import functools
import gc
import sys

import click

MODES = ("none", "flat", "gouraud", "phong")


def report(message):
    """Every human-facing message goes to stderr through here (stdout stays free for data)."""
    click.echo(message, err=True)


def note_first_compile():
    """Before the first render of a fresh install, say once that the kernels are being compiled
    (5.5-13 s on two cores here, once: polyshade.precompile). Only on a terminal: scripts and pipes
    stay quiet."""
    from ..kernels import cache_is_warm

    if sys.stderr.isatty() and not cache_is_warm():
        report("polyshade: compiling the rendering kernels (first run only, usually under 10 s) ...")


def resume_garbage_collection():
    """For a command that goes on working after its start-up (a batch, a server, many frames): the
    cyclic collector back on, if run() turned it off, with every object made so far frozen (never
    walked again). A caller that invoked main() in-process keeps its collector as it was."""
    if not gc.isenabled():
        gc.freeze()
        gc.enable()


def fail_cleanly(command):
    """Turn a PolyshadeError into its one-line message and exit code: the only place that does."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        from ..errors import PolyshadeError

        try:
            return command(*args, **kwargs)
        except PolyshadeError as exc:
            report(f"polyshade: error: {exc}")
            sys.exit(exc.exit_code)

    return wrapper


class OneLineUsageError(click.UsageError):
    """A usage error click itself caught (unknown option, bad choice, ...), shown like every other
    polyshade error: one line on stderr (click's default is usage, hint and message: three lines)."""

    def show(self, file=None):
        hint = f" (see '{self.ctx.command_path} --help')" if self.ctx is not None else ""
        report(f"polyshade: error: {self.format_message()}{hint}")


class OneLineGroup(click.Group):
    """The group, with click's usage errors (exit code 2) reported on one line."""

    def make_context(self, *args, **kwargs):
        with one_line_usage_errors():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx):
        with one_line_usage_errors():
            return super().invoke(ctx)


@contextlib.contextmanager
def one_line_usage_errors():
    try:
        yield
    except click.exceptions.NoArgsIsHelpError:  # `polyshade` alone: the help, as click shows it
        raise
    except click.UsageError as exc:
        if isinstance(exc, OneLineUsageError):
            raise
        raise OneLineUsageError(exc.format_message(), exc.ctx) from None


