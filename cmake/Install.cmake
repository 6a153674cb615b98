# Install rules and CPack (owned by the operations engineer).
