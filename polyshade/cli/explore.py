"""`polyshade explore`: the interactive explorer, served on this machine for a browser."""
import signal
import sys

import click

from ._common import fail_cleanly, note_first_compile, report, resume_garbage_collection


@click.command()
@click.argument("model", required=False, metavar="[MODEL]")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on. Anything but a loopback address makes the explorer "
                   "reachable from other machines (a warning says so).")
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="Port to listen on; 0 picks a free one.")
@click.option("--open", "open_browser", is_flag=True, help="Open the page in the default browser.")
@click.option("--threads", type=click.IntRange(min=1), help="Threads to render with. [default: all cores]")
@click.option("-v", "--verbose", is_flag=True, help="Log every request on stderr.")
@fail_cleanly
def explore(model, host, port, open_browser, threads, verbose):
    """Explore the illumination model and the shading methods in the browser.

    Serves a page with two panes side by side (Gouraud next to Phong by
    default), an error heat map and a Mach-band view, all rendered live by
    polyshade. Without MODEL the built-in icosphere is shown, with a
    tessellation control, and errors are measured against the exact ray-cast
    sphere; with MODEL (OBJ or PLY) against its Phong render.

    Prints the page's address on stdout; Ctrl-C stops the server.
    """
    from ..errors import OutputError
    from ..explore import Explorer, is_loopback, make_server

    mesh = None
    if model is not None:
        from ..mesh import load_mesh

        mesh = load_mesh(model)
    if not is_loopback(host):
        report(f"polyshade explore: warning: listening on {host}, not a loopback address: anyone who can "
               f"reach this machine can use the explorer (and make it render)")
    try:
        note_first_compile()
        resume_garbage_collection()
        server = make_server(Explorer(mesh, threads=threads), host, port, verbose=verbose)
    except OSError as error:
        raise OutputError(f"cannot listen on {host}:{port}: {error.strerror or error}") from None

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:  # from here on, Ctrl-C (or SIGTERM) at any moment stops cleanly
        click.echo(server.url)
        sys.stdout.flush()
        report(f"polyshade explore: serving {model or 'the built-in icosphere'} at {server.url} (Ctrl-C to stop)")
        if open_browser:
            import webbrowser

            webbrowser.open(server.url)
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    report("polyshade explore: stopped")
