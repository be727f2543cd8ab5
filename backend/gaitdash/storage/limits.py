"""Length limits of every stored text field: the API's schemas and the repositories use
these same numbers (a 2 MB sensor placement once made a PDF take 46 s)."""

USERNAME = 64
PASSWORD = 256  #: a password typed at login (accounts' passwords are hashed)
PASSWORD_MIN = 8  #: the shortest password an account may be given
PASSWORD_HASH = 255  #: a stored argon2 hash (about 100 characters)
PATIENT_NAME = 200
IDENTIFIER = 64
SEX = 16
DIAGNOSIS = 500
NOTES = 5000  #: patient, session and trial notes
REASON = 2000  #: a calibration's reason, why a walk is left out of reports
TRIAL_LABEL = 80  #: a walk's short label ("barefoot", "with orthosis")
#: sensor placement: at most this many entries, each key and value this long
PLACEMENT_ENTRIES = 16
PLACEMENT_KEY = 40
PLACEMENT_VALUE = 1000  #: the UI stores a sentence or three per segment
#: device options from a client: at most this many, text values this long
DEVICE_OPTIONS = 32
DEVICE_OPTION_KEY = 40
DEVICE_OPTION_TEXT = 500
#: entries of a device option that is an object or a list (a port per sensor, a sensor map)
DEVICE_OPTION_ENTRIES = 16
#: a patient search: characters and words
SEARCH_TEXT = 200
SEARCH_WORDS = 10
#: the largest id or offset a request may name (SQLite integers are 64-bit)
MAX_ID = 2**53
