"""Accounts: users, their passwords and tokens, sign-in and its rate limit.

* Passwords are stored as argon2id hashes (``argon2-cffi``'s defaults, RFC 9106's
  low-memory profile), rehashed on sign-in when those defaults change.
* Every other credential is a random secret (``secrets.token_urlsafe``, 256
  bits) of which only the SHA-256 is stored: an API token (``ppa_…``, Bearer,
  until revoked), a browser's sign-in cookie (``ppb_…``, until it expires or
  signs out) and a one-time sign-in link (``ppl_…``, used up on first use).
  A slow hash would add nothing to a secret that long, and a fast one lets a
  request find its token by an indexed lookup.
* Failed password sign-ins are counted per user name and per client address
  over a sliding window (:class:`SignInPolicy`); past either limit, sign-in is
  refused without checking the password until the oldest failure leaves the
  window.  The count lives in the database, so every server process sees it.

Errors are the service's: :class:`~prefpolicy.service.errors.Invalid` (a bad name or
password), :class:`~prefpolicy.service.errors.Conflict` (a name taken),
:class:`~prefpolicy.service.errors.NotFound`, and :class:`Unauthorized` and
:class:`RateLimited` below.
"""

from __future__ import annotations

import hashlib
import math
import re
import secrets
import threading
from dataclasses import dataclass
from datetime import timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

from ..store import Database, IntegrityError, Repository
from ..store.models import LOCAL_USER, TokenRow, User, utcnow
from .errors import Conflict, Invalid, NotFound, ServiceError

NAME_RULE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._@-]{0,99}")
NAME_HELP = "1 to 100 characters: letters, digits and . _ @ -, starting with a letter or digit"
MIN_PASSWORD = 8
MAX_PASSWORD = 1024  # argon2 takes any length; a megabyte password would only cost us time
MAX_LABEL = 100
PREFIX = {"api": "ppa_", "browser": "ppb_", "link": "ppl_"}
MAX_VERIFYING = 2  # argon2 checks at once in one process: each takes 64 MiB and a core


class Unauthorized(ServiceError):
    """No valid credentials (401)."""

    PROBLEM = "unauthorized"


class RateLimited(ServiceError):
    """Too many failed sign-ins (429); ``retry_after`` is in whole seconds."""

    PROBLEM = "rate-limited"

    def __init__(self, message: str, retry_after: int):
        super().__init__(message)
        self.retry_after = retry_after


@dataclass(frozen=True)
class SignInPolicy:
    """How long credentials last and how many failed sign-ins are let through.

    Parameters
    ----------
    browser_ttl : timedelta, default=14 days
        Life of a browser sign-in (the cookie and its stored token).
    link_ttl : timedelta, default=1 day
        Life of an unused one-time sign-in link.
    window : timedelta, default=15 minutes
        The sliding window failed sign-ins are counted over.
    max_failures_per_name : int, default=5
        Failed sign-ins for one user name in the window before sign-in is refused.
    max_failures_per_client : int, default=20
        The same for one client address (over every name it tries).
    """

    browser_ttl: timedelta = timedelta(days=14)
    link_ttl: timedelta = timedelta(days=1)
    window: timedelta = timedelta(minutes=15)
    max_failures_per_name: int = 5
    max_failures_per_client: int = 20


@dataclass(frozen=True)
class Identity:
    """Who a request acts for, and by which credential (``token`` or ``cookie``)."""

    name: str
    via: str


def digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def new_secret(kind: str) -> str:
    return PREFIX[kind] + secrets.token_urlsafe(32)


def check_name(name: str) -> str:
    if not isinstance(name, str) or not NAME_RULE.fullmatch(name):
        raise Invalid(f"user name {name!r} is not valid: {NAME_HELP}")
    return name


def check_password(password: str) -> str:
    if not isinstance(password, str) or len(password) < MIN_PASSWORD:
        raise Invalid(f"a password needs at least {MIN_PASSWORD} characters")
    if len(password) > MAX_PASSWORD:
        raise Invalid(f"a password has at most {MAX_PASSWORD} characters")
    return password


def check_label(label: str) -> str:
    label = (label or "").strip()
    if not label or len(label) > MAX_LABEL:
        raise Invalid(f"a token's label has 1 to {MAX_LABEL} characters")
    return label


class Accounts:
    """Users and credentials on one database."""

    def __init__(self, db: Database, policy: SignInPolicy | None = None):
        self.db = db
        self.policy = policy or SignInPolicy()
        self.hasher = PasswordHasher()
        self._dummy_hash: str | None = None
        self._verifying = threading.BoundedSemaphore(MAX_VERIFYING)

    # ------------------------------------------------------------ administration
    def add_user(self, name: str, password: str | None = None, *,
                 token_label: str = "created with the account") -> str:
        """Create a user (with a password, or token-only) and return a new API token."""
        check_name(name)
        hashed = None if password is None else self.hasher.hash(check_password(password))
        try:
            with self.db.write() as repo:
                user = repo.add_user(name, hashed)
                secret = new_secret("api")
                repo.add_token(user.id, "api", check_label(token_label), digest(secret), None)
        except IntegrityError:
            raise Conflict(f"there is already a user called {name!r}",
                           problem="user-exists") from None
        return secret

    def set_password(self, name: str, password: str | None) -> None:
        """Set (or, with None, remove) a user's password; their browsers are signed out
        and their sign-in links revoked."""
        hashed = None if password is None else self.hasher.hash(check_password(password))
        with self.db.write() as repo:
            user = self._user(repo, name)
            repo.set_password(user, hashed)
            repo.delete_tokens(user.id, ["browser", "link"])

    def users(self) -> list[dict]:
        with self.db.read() as repo:
            return [{"name": user.name, "password": user.password_hash is not None,
                     "sessions": n_sessions, "tokens": n_tokens, "created_at": user.created_at}
                    for user, n_sessions, n_tokens in repo.users()]

    def issue_token(self, name: str, label: str) -> tuple[dict, str]:
        """A new API token for ``name``: its description and the secret, shown only now."""
        label = check_label(label)
        secret = new_secret("api")
        with self.db.write() as repo:
            row = repo.add_token(self._user(repo, name).id, "api", label, digest(secret), None)
            return _token_view(row), secret

    def tokens(self, name: str, after: int | None = None, limit: int | None = None
               ) -> list[dict]:
        """The user's API tokens by id: the first ``limit`` (all if None) after id
        ``after``."""
        with self.db.read() as repo:
            return [_token_view(row) for row in
                    repo.tokens(self._user(repo, name).id, "api", after, limit)]

    def revoke_token(self, name: str, token_id: int) -> None:
        with self.db.write() as repo:
            if not repo.delete_token(token_id, self._user(repo, name).id, "api"):
                raise NotFound(f"{name!r} has no API token {token_id}")

    def revoke_all(self, name: str) -> int:
        """Revoke every credential of ``name`` (tokens, browsers, links); how many."""
        with self.db.write() as repo:
            return repo.delete_tokens(self._user(repo, name).id, list(PREFIX))

    def issue_link(self, name: str = LOCAL_USER) -> str:
        """A one-time sign-in link's secret for ``name`` (created, without a password,
        when missing: the ``local`` user of a first start); it replaces any earlier link."""
        check_name(name)
        secret = new_secret("link")
        with self.db.write() as repo:
            user = repo.user(name) or repo.add_user(name, None)
            repo.delete_tokens(user.id, ["link"])  # a new link replaces the last one
            repo.add_token(user.id, "link", "one-time sign-in link", digest(secret),
                           utcnow() + self.policy.link_ttl)
        return secret

    def first_start_link(self) -> str | None:
        """A one-time link for the ``local`` user when nobody can sign in otherwise, and
        nobody is signed in in a browser either (a restart does not print a new link while
        ``local`` is signed in: :meth:`issue_link` gives one on request)."""
        with self.db.read() as repo:
            if repo.anyone_can_sign_in() or repo.signed_in_browsers(utcnow()):
                return None
        return self.issue_link(LOCAL_USER)

    def signed_in_browsers(self) -> list[str]:
        """The users signed in in a browser now, by name."""
        with self.db.read() as repo:
            return repo.signed_in_browsers(utcnow())

    # ------------------------------------------------------------ requests
    def identify(self, bearer: str | None, cookie: str | None) -> Identity | None:
        """Who a request's Bearer token (first) or sign-in cookie names, if anyone."""
        now = utcnow()
        with self.db.read() as repo:
            for secret, kind, via in ((bearer, "api", "token"), (cookie, "browser", "cookie")):
                if secret and secret.startswith(PREFIX[kind]):
                    name = repo.token_owner(digest(secret), kind, now)
                    if name is not None:
                        return Identity(name, via)
        return None

    def sign_in(self, name: str, password: str, client: str) -> str:
        """The secret of a new browser sign-in, or Unauthorized / RateLimited.

        The attempt is written down as a failure *before* the password is
        checked, in the transaction that counts the failures, and struck off
        when the password is right: parallel attempts cannot all pass the
        count.  At most ``MAX_VERIFYING`` argon2 checks (64 MiB each) run at once.
        """
        now = utcnow()
        policy = self.policy
        since = now - policy.window
        name_key, client_key = name[:100], client[:64]
        with self.db.write() as repo:
            for failures, limit, what in (
                    (repo.login_failures("name", name_key, since),
                     policy.max_failures_per_name, f"user {name_key!r}"),
                    (repo.login_failures("client", client_key, since),
                     policy.max_failures_per_client, "this address")):
                if len(failures) >= limit:
                    oldest = failures[len(failures) - limit]
                    wait = max(1, math.ceil((oldest + policy.window - now).total_seconds()))
                    raise RateLimited(f"too many failed sign-ins for {what}; "
                                      f"try again in {wait} s", retry_after=wait)
            repo.prune_login_failures(since)
            attempt = repo.add_login_failure(name_key, client_key, now)
            user = repo.user(name)
            stored = user.password_hash if user is not None else None
        # The argon2 check runs outside any transaction: it takes tens of milliseconds.
        with self._verifying:
            good = self._verify(stored, password)
        if not good:
            raise Unauthorized("wrong user name or password")
        with self.db.write() as repo:
            user = repo.user(name)
            if user is None or user.password_hash != stored:
                # Deleted, or the password changed while it was being checked.
                raise Unauthorized("wrong user name or password")
            repo.delete_login_failure(attempt)
            repo.clear_login_failures(name_key)
            if stored is not None and self.hasher.check_needs_rehash(stored):
                repo.set_password(user, self.hasher.hash(password))
            repo.delete_expired_tokens(now)
            secret = new_secret("browser")
            # Its life starts now, not when the attempt began (before the argon2 check).
            repo.add_token(user.id, "browser", "browser sign-in", digest(secret),
                           utcnow() + policy.browser_ttl)
        return secret

    def sign_in_with_link(self, link: str) -> tuple[str, str]:
        """Use up a one-time link: the user's name and the secret of a new browser sign-in."""
        now = utcnow()
        invalid = Unauthorized("this sign-in link is not valid: it was used already, "
                               "has expired or was never issued")
        with self.db.write() as repo:
            found = repo.token(digest(link), "link", now) if link.startswith(PREFIX["link"]) \
                else None
            # The delete is the claim: of two requests racing with one link, one
            # deletes the row and the other deletes nothing.
            if found is None or not repo.delete_token_by_digest(digest(link), "link"):
                raise invalid
            user = found[1]
            secret = new_secret("browser")
            repo.add_token(user.id, "browser", "browser sign-in (link)", digest(secret),
                           now + self.policy.browser_ttl)
            return user.name, secret

    def sign_out(self, cookie: str | None) -> None:
        if cookie:
            with self.db.write() as repo:
                repo.delete_token_by_digest(digest(cookie), "browser")

    # ------------------------------------------------------------ internals
    def _verify(self, stored: str | None, password: str) -> bool:
        if stored is None:
            # No such user, or one without a password: spend the same time, answer the same.
            if self._dummy_hash is None:
                self._dummy_hash = self.hasher.hash(secrets.token_urlsafe(16))
            stored, expected = self._dummy_hash, False
        else:
            expected = True
        try:
            self.hasher.verify(stored, password)
            return expected
        except (VerificationError, InvalidHashError):
            return False

    @staticmethod
    def _user(repo: Repository, name: str) -> User:
        user = repo.user(name)
        if user is None:
            raise NotFound(f"there is no user called {name!r}")
        return user


def _token_view(row: TokenRow) -> dict:
    return {"id": row.id, "label": row.label, "created_at": row.created_at}


__all__ = ["Accounts", "Identity", "RateLimited", "SignInPolicy", "Unauthorized",
           "check_name", "check_password"]
