"""``prefpolicy users``: accounts, passwords and API tokens."""

from __future__ import annotations

from typing import Annotated

import typer

from .common import DbOption, db_url, fail, migrate

users_app = typer.Typer(help="Accounts: users, passwords and API tokens.", no_args_is_help=True)


PasswordStdin = Annotated[bool, typer.Option(
    "--password-stdin", help="Read the password from the first line of standard input.")]


def _accounts(db: str | None):
    """Accounts on the database, brought to the newest schema (which fails clearly)."""
    from ..service.accounts import Accounts
    from ..store import Database

    url = db_url(db)
    migrate(url, quiet=True)
    return Accounts(Database(url))


def _read_password(from_stdin: bool) -> str:
    import sys

    if from_stdin:
        password = sys.stdin.readline().rstrip("\r\n")
        if not password:
            fail("--password-stdin: no password on standard input")
        return password
    if not sys.stdin.isatty():
        fail("no terminal to ask for a password: use --password-stdin or --no-password")
    return typer.prompt("Password", hide_input=True, confirmation_prompt=True)


def _account_call(call, *args):
    from ..service.errors import ServiceError

    try:
        return call(*args)
    except ServiceError as exc:
        fail(str(exc))


@users_app.command("add")
def users_add(
    name: Annotated[str, typer.Argument(help="User name (letters, digits and . _ @ -).")],
    password_stdin: PasswordStdin = False,
    no_password: Annotated[bool, typer.Option(
        "--no-password", help="No password: the user signs in with API tokens only.")] = False,
    db: DbOption = None,
) -> None:
    """Create a user (the password is asked for) and print an API token as the last line."""
    from ..service.accounts import check_name

    _account_call(check_name, name)
    if password_stdin and no_password:
        fail("--password-stdin and --no-password exclude each other")
    accounts = _accounts(db)
    password = None if no_password else _read_password(password_stdin)
    token = _account_call(accounts.add_user, name, password)
    typer.echo(f"user {name!r} created; an API token for scripts "
               "(shown only now; send it as 'Authorization: Bearer TOKEN'):", err=True)
    typer.echo(token)


@users_app.command("passwd")
def users_passwd(
    name: Annotated[str, typer.Argument(help="User name.")],
    password_stdin: PasswordStdin = False,
    db: DbOption = None,
) -> None:
    """Set a user's password; the user's browsers are signed out."""
    accounts = _accounts(db)
    _account_call(accounts.set_password, name, _read_password(password_stdin))
    typer.echo(f"password of {name!r} changed", err=True)


@users_app.command("list")
def users_list(db: DbOption = None) -> None:
    """Every user, with whether they have a password and their numbers of sessions and tokens."""
    rows = _accounts(db).users()
    typer.echo(f"{'name':<24} {'password':>8} {'sessions':>8} {'tokens':>6}  created")
    for row in rows:
        typer.echo(f"{row['name']:<24} {'yes' if row['password'] else 'no':>8} "
                   f"{row['sessions']:>8} {row['tokens']:>6}  {row['created_at']:%Y-%m-%d %H:%M}")


@users_app.command("token")
def users_token(
    name: Annotated[str, typer.Argument(help="User name.")],
    label: Annotated[str, typer.Option(help="What the token is for.")] = "command line",
    db: DbOption = None,
) -> None:
    """Issue another API token for a user and print it as the last line."""
    view, secret = _account_call(_accounts(db).issue_token, name, label)
    typer.echo(f"API token {view['id']} ({view['label']}) for {name!r}, shown only now:",
               err=True)
    typer.echo(secret)


@users_app.command("link")
def users_link(
    name: Annotated[str, typer.Argument(help="User name.")] = "local",
    url: Annotated[str, typer.Option(help="The server's address, for the link.")]
        = "http://127.0.0.1:8000",
    db: DbOption = None,
) -> None:
    """Print a one-time sign-in link for a user (it replaces any unused one), valid 24 hours."""
    accounts = _accounts(db)
    if name != "local" and name not in {row["name"] for row in accounts.users()}:
        fail(f"there is no user called {name!r} (`prefpolicy users add {name}` creates one)")
    secret = _account_call(accounts.issue_link, name)
    typer.echo(f"A one-time sign-in link for {name!r} (valid for 24 hours, once):", err=True)
    typer.echo(f"{url.rstrip('/')}/?signin={secret}")


@users_app.command("tokens")
def users_tokens(
    name: Annotated[str, typer.Argument(help="User name.")],
    db: DbOption = None,
) -> None:
    """A user's API tokens: id, when made, label (the secrets are not kept)."""
    for view in _account_call(_accounts(db).tokens, name):
        typer.echo(f"{view['id']:>6}  {view['created_at']:%Y-%m-%d %H:%M}  {view['label']}")


@users_app.command("revoke")
def users_revoke(
    name: Annotated[str, typer.Argument(help="User name.")],
    token_id: Annotated[int | None, typer.Argument(
        help="The API token's id (see `users tokens`).")] = None,
    every: Annotated[bool, typer.Option(
        "--all", help="Revoke every token, browser sign-in and sign-in link of the user.")]
        = False,
    db: DbOption = None,
) -> None:
    """Revoke one API token, or (--all) every credential but the password."""
    if (token_id is None) == (not every):
        fail("name one token id, or --all")
    accounts = _accounts(db)
    if every:
        count = _account_call(accounts.revoke_all, name)
        typer.echo(f"{count} credential(s) of {name!r} revoked", err=True)
    else:
        _account_call(accounts.revoke_token, name, token_id)
        typer.echo(f"API token {token_id} of {name!r} revoked", err=True)
