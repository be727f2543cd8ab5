"""``storage.startup``: the data-directory lock and the database-file checks, in process."""

import os
import sqlite3

import pytest
from gaitdash.storage import sqlite_url
from gaitdash.storage.errors import (
    DatabaseDamaged,
    DatabaseEmpty,
    DatabaseUnusable,
    DataDirInUse,
)
from gaitdash.storage.startup import check_database_file, lock_data_dir


def test_the_lock_is_exclusive_names_its_holder_and_is_released(tmp_path):
    locks = lock_data_dir(tmp_path)
    assert (tmp_path / "gaitdash.lock").read_text().strip() == str(os.getpid())
    with pytest.raises(DataDirInUse, match=f"PID {os.getpid()}") as info:
        lock_data_dir(tmp_path)
    assert info.value.pid == os.getpid()
    assert str(tmp_path) in str(info.value)
    for lock in locks:
        lock.release()
    for lock in lock_data_dir(tmp_path):  # free again
        lock.release()


def test_a_database_outside_the_data_dir_is_locked_too(tmp_path):
    for name in ("elsewhere", "a", "b"):
        (tmp_path / name).mkdir()
    url = sqlite_url(tmp_path / "elsewhere" / "clinic.db")
    locks = lock_data_dir(tmp_path / "a", url)
    assert len(locks) == 2
    with pytest.raises(DataDirInUse, match=r"clinic\.db"):
        lock_data_dir(tmp_path / "b", url)
    for lock in locks:
        lock.release()
    for lock in lock_data_dir(tmp_path / "b", url):  # the data dir b was not left locked
        lock.release()
    with pytest.raises(DatabaseUnusable, match="does not exist"):
        lock_data_dir(tmp_path / "b", sqlite_url(tmp_path / "nowhere" / "clinic.db"))
    same = lock_data_dir(tmp_path / "elsewhere", url)  # the db in its own data dir: locked too
    assert len(same) == 2
    for lock in same:
        lock.release()


def test_a_data_dirs_own_database_cannot_be_taken_from_another_data_dir(tmp_path):
    """Server A on data dir a (its database a/gaitdash.db); server B on data
    dir b given A's database with --database-url got past the lock and marked A's live trial
    interrupted."""
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
    url = sqlite_url(tmp_path / "a" / "gaitdash.db")
    held = lock_data_dir(tmp_path / "a", url)
    with pytest.raises(DataDirInUse, match=r"gaitdash\.db"):
        lock_data_dir(tmp_path / "b", url)
    for lock in held:
        lock.release()
    for lock in lock_data_dir(tmp_path / "b", url):  # once A has stopped, B may use it
        lock.release()


def test_a_missing_file_and_a_real_database_pass(tmp_path, db_url):
    check_database_file(sqlite_url(tmp_path / "new.db"))
    assert not (tmp_path / "new.db").exists()
    check_database_file(db_url)
    check_database_file("postgresql://u@localhost/gaitdash")  # not a file: not checked here
    check_database_file("sqlite://")


def test_an_empty_file_needs_init(tmp_path):
    path = tmp_path / "gaitdash.db"
    path.touch()
    with pytest.raises(DatabaseEmpty, match="--init"):
        check_database_file(sqlite_url(path))
    check_database_file(sqlite_url(path), init=True)
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE other (x)")
    conn.close()
    with pytest.raises(DatabaseEmpty, match="other tables: other"):
        check_database_file(sqlite_url(path))
    check_database_file(sqlite_url(path), init=True)


@pytest.mark.parametrize(
    "make",
    [
        lambda p, _db: p.write_bytes(os.urandom(10_000)),
        lambda p, _db: p.write_bytes(b"SQLite format 3\x00" + b"\x00" * 10),
        lambda p, db: p.write_bytes(db.read_bytes()[: 4096 * 3]),
    ],
    ids=["random bytes", "short header", "truncated"],
)
def test_damaged_files_are_named_with_the_way_out(tmp_path, db_path, make):
    path = tmp_path / "damaged.db"
    make(path, db_path)
    before = path.read_bytes()
    with pytest.raises(DatabaseDamaged, match="damaged") as info:
        check_database_file(sqlite_url(path), init=True)
    assert str(path) in str(info.value) and "gaitdash backup" in str(info.value)
    assert path.read_bytes() == before


def test_a_folder_is_not_a_database(tmp_path):
    (tmp_path / "gaitdash.db").mkdir()
    with pytest.raises(DatabaseUnusable, match="folder"):
        check_database_file(sqlite_url(tmp_path / "gaitdash.db"))
