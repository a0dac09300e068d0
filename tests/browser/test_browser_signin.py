"""Signing in and out: the form, the server's refusals, one-time links, an ended sign-in,
and each user seeing only their own sessions.

Every test has its own user: failed sign-ins are counted per user name. While
signed out, the app's first question (GET /api/auth/me) answers 401, which the
browser logs itself; the tests that start signed out allow that line.
"""

import re
import uuid

import pytest

pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright for Python")

from playwright.sync_api import expect

from app_driver import open_view, screenshot, sign_in
from factories import FAST


def unique(name: str) -> str:
    return f"{name}-{uuid.uuid4().hex[:6]}"

UNAUTHORIZED = r"status of 401"


def sign_in_form(page):
    return page.locator("form.signin-form")


def expect_signed_out(page):
    expect(page.get_by_role("heading", name="Sign in", level=1)).to_be_visible()
    expect(page.get_by_role("navigation", name="Views")).to_be_hidden()
    expect(page.get_by_role("button", name="Sign out")).to_be_hidden()


def test_sign_in_with_a_password_shows_only_ones_own_sessions(signed_out_page, live_server):
    page = signed_out_page
    # Names of their own: the server lives for the whole run (and its repetitions).
    name, password = unique("dr-okafor"), "oncology-ward-7"
    token = live_server.add_user(name, password)
    mine = live_server.client(token).post("/api/sessions", json={
        "name": "Okafor's ward", "seed": 1, "settings": FAST}).json()
    other_token = live_server.add_user(unique("dr-lindqvist"), "another-long-one")
    theirs = live_server.client(other_token).post("/api/sessions", json={
        "name": "Lindqvist's ward", "seed": 1, "settings": FAST}).json()

    page.watch.allow(UNAUTHORIZED)
    page.goto("/")
    expect_signed_out(page)
    form = sign_in_form(page)
    user_field, password_field = form.get_by_label("User name"), form.get_by_label("Password")
    expect(user_field).to_be_focused()
    expect(user_field).to_have_attribute("autocomplete", "username")
    expect(password_field).to_have_attribute("autocomplete", "current-password")
    expect(password_field).to_have_attribute("type", "password")
    expect(page).to_have_title(re.compile("^Sign in"))
    screenshot(page, "signin")

    # A wrong password, sent from the keyboard: the server's words, still signed out.
    sign_in(page, name, "not-the-password", press_enter=True)
    alert = page.get_by_role("alert")
    expect(alert).to_contain_text("Could not sign in")
    expect(alert).to_contain_text("wrong user name or password")
    expect_signed_out(page)
    expect(password_field).to_have_value("")
    expect(password_field).to_be_focused()
    expect(user_field).to_have_value(name)
    screenshot(page, "signin-refused")

    password_field.fill(password)
    form.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name="Sessions", level=1)).to_be_visible()
    expect(page.locator("header")).to_contain_text(f"Signed in as {name}")
    expect(page.get_by_role("navigation", name="Views")).to_be_visible()
    expect(page.locator("#alerts")).to_be_empty()
    expect(page.locator(f'tr[data-session-id="{mine["id"]}"]')).to_contain_text("Okafor's ward")
    expect(page.locator("tbody tr")).to_have_count(1)  # not Lindqvist's, not the clinician's
    expect(page.locator("tbody")).not_to_contain_text("Lindqvist")

    # Another user's session is not there by its address either.
    page.watch.allow(r"status of 404")
    page.goto(f"/#/sessions/{theirs['id']}/query")
    expect(page.get_by_role("heading", name="Session unavailable")).to_be_visible()

    page.get_by_role("button", name="Sign out").click()
    expect_signed_out(page)
    expect(page.locator("#status")).to_contain_text("You are signed out")
    expect(page).to_have_url(re.compile(r"/#/$"))
    expect(sign_in_form(page).get_by_label("User name")).to_be_focused()
    assert page.evaluate("fetch('/api/sessions').then(r => r.status)") == 401


def test_a_sign_in_link_works_once(signed_out_page, live_server):
    page = signed_out_page
    name = "dr-haddad"
    link = live_server.app.state.accounts.issue_link(name)
    page.goto(f"/?signin={link}#/new")
    # Signed in, at the view the link named, and the token is off the address bar.
    expect(page.locator("header")).to_contain_text(f"Signed in as {name}")
    expect(page.locator("form.new-session")).to_be_visible()
    expect(page).to_have_url(f"{live_server.url}/#/new")
    expect(page.locator("#alerts")).to_be_empty()

    page.get_by_role("button", name="Sign out").click()
    expect_signed_out(page)

    page.watch.allow(UNAUTHORIZED)
    page.goto(f"/?signin={link}")
    expect_signed_out(page)
    alert = page.get_by_role("alert")
    expect(alert).to_contain_text("Sign-in link not valid")
    expect(alert).to_contain_text("This sign-in link is not valid any more")
    expect(page).to_have_url(f"{live_server.url}/")
    expect(sign_in_form(page).get_by_label("User name")).to_be_focused()


def test_an_ended_sign_in_asks_again_and_returns_to_the_view(page, live_server):
    sid = live_server.client().post("/api/sessions", json={
        "name": "Night shift", "seed": 4, "settings": FAST}).json()["id"]
    page.goto(f"/#/sessions/{sid}/best")
    expect(page.locator(".best-view .js-plotly-plot").first).to_be_visible()
    expect(page.locator("header")).to_contain_text(f"Signed in as {live_server.user}")

    page.context.clear_cookies()  # as when the sign-in expires
    page.watch.allow(UNAUTHORIZED)
    open_view(page, "What it learned")
    expect_signed_out(page)
    expect(page.get_by_role("alert")).to_contain_text("Your sign-in has expired; sign in again.")
    expect(page).to_have_url(re.compile(rf"#/sessions/{sid}/learned$"))  # the route is kept

    sign_in(page, live_server.user, live_server.password)
    expect(page.locator(".learned-view [data-nothing-learned]")).to_contain_text("Nothing learned yet")
    expect(page.locator(".session-title")).to_have_text("Night shift")
    expect(page.locator("#alerts")).to_be_empty()


def test_too_many_failed_sign_ins_say_how_long_to_wait(signed_out_page, live_server):
    page = signed_out_page
    name, password = unique("dr-moreau"), "right-but-too-late"
    live_server.add_user(name, password)
    # Someone guessed at this browser's sign-in before.
    for _ in range(live_server.app.state.accounts.policy.max_failures_per_name):
        response = page.context.request.post(f"{live_server.url}/api/auth/login",
                                             data={"name": name, "password": "guessing"})
        assert response.status == 401

    page.watch.allow(UNAUTHORIZED)
    page.watch.allow(r"status of 429")
    page.goto("/")
    sign_in(page, name, password)
    alert = page.get_by_role("alert")
    expect(alert).to_contain_text("Too many failed sign-ins")
    expect(alert).to_contain_text(re.compile(r"try again in \d+ s"))
    expect_signed_out(page)
