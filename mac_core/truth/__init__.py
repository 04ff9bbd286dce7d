"""The exact truth the theory speaks of: readable maths (`exact`) and its compiled recorder (`recorder`)."""
