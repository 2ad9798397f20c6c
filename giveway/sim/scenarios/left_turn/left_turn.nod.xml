<nodes>
    <node id="C" x="0.00" y="0.00" type="priority"/>
    <node id="W" x="-150.00" y="0.00" type="dead_end"/>
    <node id="E" x="150.00" y="0.00" type="dead_end"/>
    <node id="S" x="0.00" y="-150.00" type="dead_end"/>
    <node id="N" x="0.00" y="150.00" type="dead_end"/>
</nodes>
