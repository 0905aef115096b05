"""constraint_explorer node: exploration after a contact, constraint estimate (METHOD.md section
3)."""
