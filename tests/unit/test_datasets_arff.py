"""Reading ARFF files (the UCR/UEA archive's univariate and multivariate relational
forms), the clear errors bad ones get, and the refusal of formats that are not read."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.recognition.datasets import FORMATS, DatasetError, read_examples
from tests.unit.test_datasets import TS  # the same toy set in the .ts format

ARFF = Path(__file__).resolve().parents[1] / "data" / "arff"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_the_univariate_fixture_reads_without_its_padding():
    data = read_examples(str(ARFF / "ToyUnivariate_TRAIN.arff"))
    assert data.labels == ["1", "1", "1", "2", "2", "2"]  # "1.0" is class 1
    assert data.channels == 1
    assert [len(e) for e in data.examples] == [6, 5, 6, 6, 4, 6]
    np.testing.assert_allclose(data.examples[4][:, 0], [2.9, 2.1, 0.9, 0.1])


def test_the_multivariate_fixture_reads_as_dimensions_by_time():
    data = read_examples(str(ARFF / "ToyMultivariate_TRAIN.arff"))
    assert data.labels == ["Standing"] * 3 + ["Arm raise"] * 3
    assert data.channels == 2
    np.testing.assert_allclose(data.examples[3], [[0.0, 9.8], [2.0, 7.0], [4.0, 4.0],
                                                  [2.0, 7.0], [0.0, 9.8]])
    assert data.examples[1].shape == (4, 2)  # the '?' padding dropped on both dimensions


# The .ts example of test_datasets.py, as the archive writes it in ARFF.
RELATIONAL = """% the UEA archive's relational ARFF
@relation 'Toy'
@attribute relationalAtt relational
@attribute att0 numeric
@attribute att1 numeric
@attribute att2 numeric
@attribute att3 numeric
@end relationalAtt
@attribute activity {Walking,Badminton}
@data
'0.1,0.2,0.3,?\\n1.0,2.0,3.0,?',Walking

'4,5,6,7\\n8,9,10,11',Badminton
"""


def test_an_arff_file_reads_as_its_ts_twin(tmp_path):
    arff = read_examples(str(write(tmp_path / "toy.arff", RELATIONAL)))
    ts = read_examples(str(write(tmp_path / "toy.ts", TS)))
    assert arff.labels == ts.labels == ["Walking", "Badminton"]
    for a, b in zip(arff.examples, ts.examples, strict=True):
        np.testing.assert_array_equal(a, b)


def test_header_case_tabs_quoted_names_and_a_latin1_comment(tmp_path):
    text = ("% mesures en \xb5s\n@RELATION toy\n@ATTRIBUTE 'time 1'\tNUMERIC\n"
            "@attribute t2 real\n@attribute t3 integer\n@attribute class {'a, b', c}\n"
            "@DATA\n1,2,3,'a, b'\n4,5,6,c\n")
    path = tmp_path / "latin1.arff"
    path.write_bytes(text.encode("latin-1"))
    data = read_examples(str(path))
    assert data.labels == ["a, b", "c"]
    np.testing.assert_array_equal(data.examples[1][:, 0], [4, 5, 6])


UNIVARIATE = """@relation toy
@attribute t1 numeric
@attribute t2 numeric
@attribute t3 numeric
@attribute target {1,2}
@data
1,2,3,1
4,5,6,2
"""


@pytest.mark.parametrize(("text", "message"), [
    (UNIVARIATE.split("@data")[0], "no @data line: not an ARFF file"),
    (UNIVARIATE.replace("@data\n", ""), ":6: data before the @data line"),
    (UNIVARIATE.replace("target {1,2}", "target numeric"),
     ":5: the last attribute, target, is numeric: a regression target"),
    (UNIVARIATE.replace("t2 numeric", "t2 string"), ":3: attribute t2: type string is not read"),
    (UNIVARIATE.replace("4,5,6,2", "4,5,6,3"), ":8: label '3' is not one the class"),
    (UNIVARIATE.replace("4,5,6,2", "4,5,6,?"), r":8: the class is missing \('\?'\)"),
    # scipy.io.arff reads this row as 4,5,6 and drops the 7th value
    (UNIVARIATE.replace("4,5,6,2", "4,5,6,7,2"), ":8: 5 fields, the header declares 3 values"),
    (UNIVARIATE.replace("4,5,6,2", "4,5,2"), ":8: 3 fields, the header declares 3 values"),
    (UNIVARIATE.replace("4,5,6,2", "4,x,6,2"), ":8: not a number: 'x'"),
    (UNIVARIATE.replace("4,5,6,2", "4,?,6,2"), r":8: NaN, \? or infinity inside the series"),
    (UNIVARIATE.replace("4,5,6,2", "{0 4,1 5,2 6,3 2}"), ":8: sparse ARFF data is not read"),
    (UNIVARIATE.replace("@attribute t2 numeric\n@attribute t3 numeric\n", ""),
     "1 numeric attribute.s. before the class"),
    (UNIVARIATE.split("@data")[0] + "@data\n", "no examples after @data"),
    (UNIVARIATE.replace("@relation toy", "@relation toy\n@frobnicate yes"),
     ":2: unknown header @frobnicate"),
])
def test_bad_univariate_arff_files_name_the_line(tmp_path, text, message):
    path = write(tmp_path / "bad.arff", text)
    with pytest.raises(DatasetError, match=message):
        read_examples(str(path))


@pytest.mark.parametrize(("old", "new", "message"), [
    ("'4,5,6,7\\n8,9,10,11',Badminton", "'4,5,6,7',Badminton",
     ":13: 1 dimension.s., the first example has 2"),
    ("'4,5,6,7\\n8,9,10,11',Badminton", "'4,5,6,7\\n8,9,10',Badminton",
     ":13: dimension 2: 3 values, the relational attribute declares 4 time points"),
    ("'4,5,6,7\\n8,9,10,11',Badminton", "'4,5,6,7\\n8,9,10,?',Badminton",
     r":13: its dimensions have different lengths \(4, 3\)"),
    ("'4,5,6,7\\n8,9,10,11',Badminton", "'4,5,6,7\\n8,9,10,11,Badminton",
     ":13: a quoted value is not closed"),
    ("'4,5,6,7\\n8,9,10,11',Badminton", "'4,5,6,7\\n8,9,10,11',Badminton,extra",
     ":13: 3 fields, the header declares one relational value and the class"),
    ("@end relationalAtt\n@attribute activity {Walking,Badminton}\n", "",
     ":8: @data before @end relationalAtt"),
    ("@end relationalAtt\n", "", ":8: the relational attribute relationalAtt's attributes "
     "must be numeric .time points., activity is nominal"),
    ("@attribute att3 numeric", "@attribute att3 {a,b}",
     ":7: the relational attribute relationalAtt's attributes must be numeric"),
    ("@end relationalAtt\n", "@end relationalAtt\n@attribute extra numeric\n",
     ":9: attribute extra: read are numeric time points then the class, or one relational"),
])
def test_bad_relational_arff_files_name_the_line(tmp_path, old, new, message):
    assert old in RELATIONAL
    path = write(tmp_path / "bad.arff", RELATIONAL.replace(old, new))
    with pytest.raises(DatasetError, match=message):
        read_examples(str(path))


def test_a_binary_arff_file_is_a_clear_error(tmp_path):
    path = tmp_path / "data.arff"
    path.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(DatasetError, match="data.arff: not a text file"):
        read_examples(str(path))


@pytest.mark.parametrize("name", ["data.xlsx", "data.npy", "data.json", "data.tsv.gz"])
def test_other_formats_are_refused_with_the_formats_read(tmp_path, name):
    path = write(tmp_path / name, "1\t0.1\t0.2\n")
    with pytest.raises(DatasetError) as refused:
        read_examples(str(path))
    message = str(refused.value)
    assert f"{name}: {Path(name).suffix} files are not read" in message
    assert all(text in message for text in FORMATS)
    for suffix in (".tsv", ".ts", ".arff", ".csv"):
        assert suffix in message


def test_an_arff_file_goes_alone(tmp_path):
    arff = write(tmp_path / "toy.arff", UNIVARIATE)
    tsv = write(tmp_path / "X.tsv", "1\t0.1\t0.2\n")
    with pytest.raises(DatasetError, match="one .arff file"):
        read_examples(f"{arff},{tsv}")
