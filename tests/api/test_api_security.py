"""Accounts and access: credentials on every route, users apart, cross-site writes, sign-in.

Routes are enumerated from the OpenAPI schema, so that a new route is covered
the day it is added.
"""

from __future__ import annotations

import hashlib
import sqlite3
import time
from datetime import timedelta

import pytest

from factories import answer_open, bearer, db_url, make_client, make_session, other_user, state_of
from prefpolicy.api.auth import COOKIE, OPEN
from prefpolicy.service.accounts import SignInPolicy

PASSWORD = "a long enough password"
# A valid body for each write, so that a refusal cannot come from the body.
BODIES = {
    ("post", "/api/sessions"): {"name": "x"},
    ("post", "/api/sessions/{session_id}/answers"): {"query_id": 0, "ranking": [[0], [1]]},
    ("post", "/api/sessions/{session_id}/auto"): {"n": 1},
    ("post", "/api/sessions/{session_id}/undo"): {"query_id": 0},
    ("post", "/api/sessions/{session_id}/members"): {"username": "x", "role": "expert"},
    ("post", "/api/sessions/import"): {"format": "prefpolicy-session"},
    ("post", "/api/tokens"): {"label": "x"},
    ("post", "/api/auth/login"): {"name": "x", "password": "y"},
    ("post", "/api/auth/link"): {"token": "x"},
}


def operations(client) -> list[tuple[str, str]]:
    """Every operation of the schema (under /api/v1), and the same under its alias /api."""
    paths = client.get("/openapi.json").json()["paths"]
    return sorted((method, route) for path, ops in paths.items() for method in ops
                  for route in (path, path.replace("/api/v1/", "/api/", 1)))


def fill(path: str, session_id: str = "0123456789abcdef", pid: int = 0, token_id: int = 1,
         job_id: str = "0123456789abcdef0123456789abcdef", username: str = "x") -> str:
    return path.format(session_id=session_id, pid=pid, token_id=token_id, job_id=job_id,
                       username=username)


def call(client, method: str, path: str, url: str, **kwargs):
    body = BODIES.get((method, path.replace("/api/v1/", "/api/", 1)))
    return client.request(method.upper(), url, json=body, **kwargs)


def signed_in(client, name: str, password: str = PASSWORD) -> str:
    """Sign ``client`` in by password (a user created here); the cookie's secret."""
    client.app.state.accounts.add_user(name, password)
    response = client.post("/api/auth/login", json={"name": name, "password": password},
                           headers={"Authorization": ""})
    assert response.status_code == 200, response.text
    return response.cookies[COOKIE]


# ------------------------------------------------------------------ 401 everywhere
def test_only_health_and_sign_in_are_open(client):
    opened = {(m.upper(), p) for m, p in operations(client)} & OPEN
    assert opened == {(method, prefix + path) for prefix in ("/api", "/api/v1")
                      for method, path in (("GET", "/health"), ("POST", "/auth/login"),
                                           ("POST", "/auth/link"))}


@pytest.mark.parametrize("credentials", ["none", "bad token", "revoked token", "stale cookie"])
def test_every_route_needs_credentials(tmp_path, credentials):
    with make_client(tmp_path, user=None) as anonymous:
        accounts = anonymous.app.state.accounts
        headers = {}
        if credentials == "bad token":
            headers = bearer("ppa_" + "x" * 43)
        elif credentials == "revoked token":
            token = accounts.add_user("gone")
            token_id = accounts.tokens("gone")[0]["id"]
            accounts.revoke_token("gone", token_id)
            headers = bearer(token)
        elif credentials == "stale cookie":
            cookie = signed_in(anonymous, "signedout")
            anonymous.post("/api/auth/logout")
            headers = {"Cookie": f"{COOKIE}={cookie}"}
        anonymous.cookies.clear()
        checked = 0
        for method, path in operations(anonymous):
            if (method.upper(), path) in OPEN:
                continue
            response = call(anonymous, method, path, fill(path), headers=headers)
            assert response.status_code == 401, (method, path, response.text)
            assert response.headers["www-authenticate"] == "Bearer"
            assert response.json()["detail"]
            checked += 1
        assert checked >= 20


def test_401_comes_before_any_other_answer(tmp_path):
    with make_client(tmp_path, user=None) as anonymous:
        huge = anonymous.post("/api/sessions", content=b"x" * (2 << 20),
                              headers={"Content-Type": "text/plain"})
        assert huge.status_code == 401
        assert anonymous.get("/api/no/such/route").status_code == 401


def test_health_and_the_app_need_no_sign_in(tmp_path):
    with make_client(tmp_path, user=None) as anonymous:
        assert anonymous.get("/api/health").status_code == 200
        assert anonymous.get("/").status_code == 200


# ------------------------------------------------------------------ users apart
def test_another_users_session_is_404_on_every_route(client):
    sid = make_session(client)["id"]
    answer_open(client, sid)
    before = state_of(client, sid)
    intruder = other_user(client, "intruder")
    checked = 0
    for method, path in operations(client):
        if "{session_id}" not in path:
            continue
        url = fill(path, session_id=sid, pid=0)
        response = call(client, method, path, url, headers=intruder)
        assert response.status_code == 404, (method, path, response.text)
        assert response.json()["detail"] == f"no session {sid!r}"
        checked += 1
    assert checked >= 12
    assert client.get("/api/sessions", headers=intruder).json() == []
    assert state_of(client, sid) == before  # the owner sees nothing changed


def test_a_users_tokens_are_their_own(client):
    intruder = other_user(client, "intruder")
    mine = client.get("/api/tokens").json()
    assert len(mine) == 1
    assert client.delete(f"/api/tokens/{mine[0]['id']}", headers=intruder).status_code == 404
    assert client.get("/api/tokens").json() == mine


def test_tokens_are_issued_listed_and_revoked(client):
    made = client.post("/api/tokens", json={"label": "nightly script"})
    assert made.status_code == 201
    secret = made.json()["token"]
    assert client.get("/api/auth/me", headers=bearer(secret)).json() == \
        {"name": "tester", "via": "token"}
    listed = client.get("/api/tokens").json()
    assert [t["label"] for t in listed] == ["created with the account", "nightly script"]
    assert all("token" not in t for t in listed)
    assert made.headers["Location"] == f"/api/v1/tokens/{made.json()['id']}"
    assert client.delete(made.headers["Location"]).status_code == 204
    assert client.get("/api/auth/me", headers=bearer(secret)).status_code == 401
    assert client.delete(f"/api/tokens/{made.json()['id']}").status_code == 404


# ------------------------------------------------------------------ cross-site writes
def test_a_cross_site_post_with_a_valid_cookie_is_refused(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        signed_in(browser, "clinician")
        assert browser.get("/api/sessions").status_code == 200
        for headers in ({"Origin": "https://evil.example", "Sec-Fetch-Site": "cross-site"},
                        {"Origin": "https://evil.example"},
                        {"Sec-Fetch-Site": "same-site"},
                        {"Origin": "null"}):
            refused = browser.post("/api/sessions", json={"name": "forged"}, headers=headers)
            assert refused.status_code == 403, headers
            assert "cross-site request refused" in refused.json()["detail"]
        assert browser.get("/api/sessions").json() == []
        # The same browser's own writes go through: Fetch Metadata says so, or (from a
        # browser without it) the Origin is this host, or the user typed it (none).
        for headers in ({"Origin": "http://testserver", "Sec-Fetch-Site": "same-origin"},
                        {"Origin": "http://testserver"}, {"Sec-Fetch-Site": "none"}):
            own = browser.post("/api/sessions", json={"name": "mine", "settings": {"rounds": 3}},
                               headers=headers)
            assert own.status_code == 201, (headers, own.text)
        sid = own.json()["id"]
        forged_delete = browser.delete(f"/api/sessions/{sid}",
                                       headers={"Origin": "https://evil.example"})
        assert forged_delete.status_code == 403
        assert browser.get(f"/api/sessions/{sid}").status_code == 200
        assert len(browser.get("/api/sessions").json()) == 3
        # Nor can another site sign the browser in or out (login CSRF).
        forged_login = browser.post("/api/auth/login", json={"name": "clinician",
                                                             "password": PASSWORD},
                                    headers={"Sec-Fetch-Site": "cross-site"})
        assert forged_login.status_code == 403
        assert browser.post("/api/auth/logout",
                            headers={"Sec-Fetch-Site": "cross-site"}).status_code == 403
        assert browser.get("/api/auth/me").json()["via"] == "cookie"


def test_trusted_origins_may_write(tmp_path):
    with make_client(tmp_path, trusted_origins=("https://ward.example",)) as trusted:
        response = trusted.post("/api/sessions", json={"name": "x"},
                                headers={"Origin": "https://ward.example",
                                         "Sec-Fetch-Site": "cross-site"})
        assert response.status_code == 201


# ------------------------------------------------------------------ sign-in
def test_sign_in_sets_a_protected_cookie_and_sign_out_ends_it(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        browser.app.state.accounts.add_user("clinician", PASSWORD)
        response = browser.post("/api/auth/login", json={"name": "clinician",
                                                         "password": PASSWORD})
        assert response.json() == {"name": "clinician", "via": "cookie"}
        cookie = response.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=lax" in cookie and "path=/" in cookie
        assert "secure" not in cookie  # plain HTTP here; behind HTTPS the cookie is Secure
        secret = response.cookies[COOKIE]
        assert browser.post("/api/auth/logout").status_code == 204
        browser.cookies.clear()
        replayed = browser.get("/api/sessions", headers={"Cookie": f"{COOKIE}={secret}"})
        assert replayed.status_code == 401


def test_the_cookie_is_secure_behind_https(tmp_path):
    from fastapi.testclient import TestClient

    from prefpolicy.api import Settings, create_app

    app = create_app(Settings(database_url=db_url(tmp_path)))
    app.state.accounts.add_user("clinician", PASSWORD)
    with TestClient(app, base_url="https://ward.example") as browser:
        response = browser.post("/api/auth/login", json={"name": "clinician",
                                                         "password": PASSWORD})
        assert "secure" in response.headers["set-cookie"].lower()


def test_a_browser_sign_in_expires(tmp_path):
    policy = SignInPolicy(browser_ttl=timedelta(seconds=2))
    with make_client(tmp_path, user=None, sign_in=policy) as browser:
        cookie = {"Cookie": f"{COOKIE}={signed_in(browser, 'clinician')}"}
        browser.cookies.clear()  # sent by hand: the client would drop it at Max-Age itself
        assert browser.get("/api/sessions", headers=cookie).status_code == 200
        time.sleep(2.2)
        assert browser.get("/api/sessions", headers=cookie).status_code == 401


def test_wrong_passwords_are_rate_limited(tmp_path):
    policy = SignInPolicy(max_failures_per_name=3, window=timedelta(seconds=5))
    with make_client(tmp_path, user=None, sign_in=policy) as browser:
        accounts = browser.app.state.accounts
        accounts.add_user("clinician", PASSWORD)
        accounts.add_user("colleague", PASSWORD)
        for _ in range(3):
            wrong = browser.post("/api/auth/login", json={"name": "clinician",
                                                          "password": "not it at all"})
            assert wrong.status_code == 401
            assert wrong.json()["detail"] == "wrong user name or password"
        # Past the limit even the right password is refused, and no cookie is set.
        limited = browser.post("/api/auth/login", json={"name": "clinician",
                                                        "password": PASSWORD})
        assert limited.status_code == 429
        wait = int(limited.headers["retry-after"])
        assert 1 <= wait <= 5
        assert "too many failed sign-ins for user 'clinician'" in limited.json()["detail"]
        assert COOKIE not in limited.cookies
        # Another user is not locked out by it.
        assert browser.post("/api/auth/login", json={"name": "colleague",
                                                     "password": PASSWORD}).status_code == 200
        time.sleep(wait + 0.1)  # the oldest failure leaves the window
        assert browser.post("/api/auth/login", json={"name": "clinician",
                                                     "password": PASSWORD}).status_code == 200


def test_one_address_trying_many_names_is_rate_limited(tmp_path):
    policy = SignInPolicy(max_failures_per_client=4)
    with make_client(tmp_path, user=None, sign_in=policy) as browser:
        for k in range(4):
            assert browser.post("/api/auth/login", json={"name": f"guess{k}",
                                                         "password": "password1"}).status_code == 401
        limited = browser.post("/api/auth/login", json={"name": "guess9", "password": "x"})
        assert limited.status_code == 429
        assert "this address" in limited.json()["detail"]


def test_unknown_user_and_wrong_password_read_the_same(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        browser.app.state.accounts.add_user("clinician", PASSWORD)
        browser.app.state.accounts.add_user("robot")  # tokens only, no password
        unknown = browser.post("/api/auth/login", json={"name": "nobody", "password": PASSWORD})
        wrong = browser.post("/api/auth/login", json={"name": "clinician", "password": "nope"})
        token_only = browser.post("/api/auth/login", json={"name": "robot", "password": "x"})
        assert unknown.status_code == wrong.status_code == token_only.status_code == 401
        assert unknown.json() == wrong.json() == token_only.json()


def test_a_sign_in_link_works_once(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        accounts = browser.app.state.accounts
        assert accounts.first_start_link() is not None  # nobody can sign in yet
        link = accounts.issue_link("local")
        used = browser.post("/api/auth/link", json={"token": link})
        assert used.json() == {"name": "local", "via": "cookie"}
        assert browser.get("/api/auth/me").json()["name"] == "local"
        browser.cookies.clear()
        again = browser.post("/api/auth/link", json={"token": link})
        assert again.status_code == 401 and "not valid" in again.json()["detail"]
        accounts.add_user("clinician", PASSWORD)
        assert accounts.first_start_link() is None  # someone can sign in now


def test_no_new_first_start_link_while_local_is_signed_in_in_a_browser(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        accounts = browser.app.state.accounts
        link = accounts.first_start_link()
        assert accounts.signed_in_browsers() == []
        assert browser.post("/api/auth/link", json={"token": link}).status_code == 200
        assert accounts.signed_in_browsers() == ["local"]
        assert accounts.first_start_link() is None  # a restart prints none
        assert browser.get("/api/auth/me").json()["name"] == "local"  # and signs no one out
        browser.post("/api/auth/logout")
        assert accounts.signed_in_browsers() == []
        assert accounts.first_start_link() is not None  # signed out: a link again


def test_a_link_expires(tmp_path):
    policy = SignInPolicy(link_ttl=timedelta(seconds=1))
    with make_client(tmp_path, user=None, sign_in=policy) as browser:
        link = browser.app.state.accounts.issue_link("local")
        time.sleep(1.2)
        assert browser.post("/api/auth/link", json={"token": link}).status_code == 401


# ------------------------------------------------------------------ nothing in clear
def test_no_secret_is_stored_in_clear(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        accounts = browser.app.state.accounts
        api_token = accounts.add_user("clinician", PASSWORD)
        _, second = accounts.issue_token("clinician", "script")
        link = accounts.issue_link("clinician")
        cookie = browser.post("/api/auth/login", json={"name": "clinician",
                                                       "password": PASSWORD}).cookies[COOKIE]
        secrets = [PASSWORD, api_token, second, link, cookie]
        connection = sqlite3.connect(tmp_path / "test.sqlite")
        try:
            cells = []
            tables = [t for (t,) in connection.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")]
            for table in tables:
                for row in connection.execute(f'SELECT * FROM "{table}"'):
                    cells += [str(cell) for cell in row]
            dump = "\n".join(connection.iterdump())
            (stored_hash,) = connection.execute(
                "SELECT password_hash FROM users WHERE name = 'clinician'").fetchone()
            digests = {d for (d,) in connection.execute("SELECT digest FROM tokens")}
        finally:
            connection.close()
        for secret in secrets:
            assert not any(secret in cell for cell in cells)
            assert secret not in dump
        assert stored_hash.startswith("$argon2id$")
        assert accounts.hasher.verify(stored_hash, PASSWORD)
        # What is kept of a token is its SHA-256, enough to recognise it and no more.
        assert {hashlib.sha256(s.encode()).hexdigest() for s in secrets[1:]} <= digests


# ------------------------------------------------------------------ limits
def test_a_ranking_carries_at_most_1000_policies(client):
    sid = make_session(client)["id"]
    before = state_of(client, sid)
    levels = client.post(f"/api/sessions/{sid}/answers",
                         json={"query_id": 0, "ranking": [list(range(600)),
                                                          list(range(600, 1100))]})
    assert levels.status_code == 422
    assert "at most 1000 policy ids; this one has 1100" in levels.json()["detail"]
    for ranking in ([list(range(1001))], list(range(1001))):
        response = client.post(f"/api/sessions/{sid}/answers",
                               json={"query_id": 0, "ranking": ranking})
        assert response.status_code == 422
        assert "at most 1000 items" in response.json()["detail"]
    assert state_of(client, sid) == before


def test_a_patient_out_of_range_is_refused(client):
    response = client.post("/api/sessions", json={"name": "x", "patient": {"tumor0": 1e308}})
    assert response.status_code == 422
    assert response.json()["detail"] == "patient.tumor0 must be a number in [0, 100], got 1e+308"
    assert client.get("/api/sessions").json() == []


def test_the_most_extreme_patient_in_range_still_works(client):
    # Every model parameter at its bound, 120 months: states reach 1e126, survival 0,
    # and nothing overflows the range of numbers.
    patient = {"tumor0": 100, "toxicity0": 100, "a1": 10, "a2": 10, "mu1": 100, "mu2": 100}
    response = client.post("/api/sessions", json={"name": "x", "patient": patient,
                                                  "horizon": 120, "method": "es"})
    assert response.status_code == 201, response.text
    sid = response.json()["id"]
    assert client.post(f"/api/sessions/{sid}/auto", json={"n": 3}).status_code == 200


def test_sign_out_ends_the_cookie_whatever_else_is_sent(tmp_path):
    with make_client(tmp_path) as client:  # a Bearer token on every request
        cookie = signed_in(client, "clinician")
        assert client.post("/api/auth/logout").status_code == 204
        client.cookies.clear()
        stale = client.get("/api/auth/me", headers={"Authorization": "",
                                                    "Cookie": f"{COOKIE}={cookie}"})
        assert stale.status_code == 401


def test_the_cookie_is_found_among_any_others(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        cookie = signed_in(browser, "clinician")
        browser.cookies.clear()
        # Cookies another app on this host may set, that a strict parser gives up on.
        noise = 'other="x; a=b c; json={"k":1}; slow="' + "\\" * 5000 + '"'
        response = browser.get("/api/auth/me", headers={"Cookie": f"{noise}; {COOKIE}={cookie}"})
        assert response.status_code == 200, response.text


def test_links_replace_each_other_and_a_new_password_revokes_them(tmp_path):
    with make_client(tmp_path, user=None) as browser:
        accounts = browser.app.state.accounts
        first = accounts.issue_link("local")
        second = accounts.issue_link("local")
        assert browser.post("/api/auth/link", json={"token": first}).status_code == 401
        accounts.set_password("local", PASSWORD)
        assert browser.post("/api/auth/link", json={"token": second}).status_code == 401


def test_text_with_a_nul_is_refused(client):
    for path, body in (("/api/sessions", {"name": "a\u0000b"}),
                       ("/api/tokens", {"label": "a\u0000b"}),
                       ("/api/auth/login", {"name": "a\u0000b", "password": "x"})):
        response = client.post(path, json=body)
        assert response.status_code == 422, (path, response.text)
        assert "NUL" in response.json()["detail"]
