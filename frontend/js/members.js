// A session's panel: its owner, then the accounts on it as experts (who answer) or
// observers (who read). The owner sees a form to add a user name with a role and a
// Remove button per member; the others see the list.

import { api } from "./api.js";
import { h, clear } from "./dom.js";
import { showError, showNotice } from "./notify.js";

const ROLE_NAMES = { owner: "owner", expert: "expert (answers)", observer: "observer (reads)" };

/** The panel's element, filled from `listing` (GET …/members); `onChange(listing)` after a change. */
export function membersPanel(sessionId, listing, onChange = () => {}) {
  const panel = h("section", { class: "members-panel", "aria-labelledby": "members-heading" });
  render(panel, sessionId, listing, onChange);
  return panel;
}

function render(panel, sessionId, listing, onChange) {
  const owner = listing.role === "owner";
  const reload = async (said) => {
    const fresh = await api.members(sessionId);
    render(panel, sessionId, fresh, onChange);
    onChange(fresh);
    if (said) showNotice(said);
  };
  const rows = listing.members.map((member) => h("li", {
    class: "member", dataset: { member: member.username, role: member.role } },
  h("span", { class: "member-name" }, member.username),
  h("span", { class: "chip-meta member-role" }, ROLE_NAMES[member.role] || member.role),
  owner && member.role !== "owner" ? h("button", {
    type: "button", class: "btn btn-secondary btn-small", "aria-label": `Remove ${member.username}`,
    onclick: async (event) => {
      event.currentTarget.disabled = true;
      try {
        await api.removeMember(sessionId, member.username);
        await reload(`${member.username} is no longer on this session's panel.`);
      } catch (error) {
        showError(error, { title: `Could not remove ${member.username}` });
        event.target.disabled = false;
      }
    } }, "Remove") : null));
  clear(panel).append(
    h("h2", { id: "members-heading", class: "members-heading" }, "Panel"),
    h("ul", { class: "members-list" }, rows),
    owner ? addForm(sessionId, reload) : null);
}

function addForm(sessionId, reload) {
  const name = h("input", { id: "member-name", type: "text", required: true, maxlength: 100,
    autocomplete: "off", placeholder: "user name" });
  const role = h("select", { id: "member-role" },
    h("option", { value: "expert" }, "expert (answers)"),
    h("option", { value: "observer" }, "observer (reads)"));
  const button = h("button", { type: "submit", class: "btn btn-secondary" }, "Add");
  return h("form", { class: "members-add", onsubmit: async (event) => {
    event.preventDefault();
    if (!name.reportValidity()) return;
    button.disabled = true;
    try {
      const added = await api.addMember(sessionId, name.value.trim(), role.value);
      await reload(`${added.username} is on this session's panel as ${added.role}.`);
    } catch (error) {
      showError(error, { title: "Could not add the member" });
      button.disabled = false;
    }
  } },
  h("label", { for: "member-name" }, "Add a user"), name,
  h("label", { for: "member-role", class: "visually-hidden" }, "Role"), role, button);
}
