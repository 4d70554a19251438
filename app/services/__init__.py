"""Services: the only code that writes to the database and commits.

Each function takes the SQLAlchemy session (and any store) as an argument, does one job in one
transaction, and raises ``app.errors.ApiError`` (or a domain error) without changing anything
when the request is wrong.
"""
