"""doc/nodes.md's parameter tables are what the schemas say (every default written once, in
isoglide_ros.settings and isoglide_ros.model.params), and each schema has its table."""

import re

from isoglide_ros.schema import parameter_specs
from isoglide_ros.tools import parameter_tables

TEXT = parameter_tables.DOC.read_text(encoding='utf-8')


def test_every_table_is_generated_from_its_schema():
    assert parameter_tables.render(TEXT) == TEXT, (
        f'stale: run {parameter_tables.GENERATOR}')


def test_each_schema_has_one_table_with_every_parameter():
    assert sorted(parameter_tables.blocks(TEXT)) == sorted(parameter_tables.schemas())
    for name, cls in parameter_tables.schemas().items():
        block = TEXT.split(f'<!-- BEGIN parameters {name} ')[1].split('<!-- END')[0]
        listed = re.findall(r'^\| `([^`]+)`', block, re.M)
        assert listed == [spec.name for spec in parameter_specs(cls)], name


def test_the_check_option_fails_on_a_stale_table(tmp_path, capsys):
    stale = tmp_path / 'nodes.md'
    stale.write_text(TEXT.replace('| `rate` [Hz] | 500 |', '| `rate` [Hz] | 400 |', 1))
    assert parameter_tables.main([str(stale), '--check']) == 1
    assert 'stale' in capsys.readouterr().err
    assert parameter_tables.main([str(stale)]) == 0
    assert stale.read_text() == TEXT
