<nodes>
    <node id="rS" x="0.00" y="-20.00" type="priority"/>
    <node id="oS" x="0.00" y="-170.00" type="dead_end"/>
    <node id="rE" x="20.00" y="0.00" type="priority"/>
    <node id="oE" x="170.00" y="0.00" type="dead_end"/>
    <node id="rN" x="0.00" y="20.00" type="priority"/>
    <node id="oN" x="0.00" y="170.00" type="dead_end"/>
    <node id="rW" x="-20.00" y="0.00" type="priority"/>
    <node id="oW" x="-170.00" y="0.00" type="dead_end"/>
</nodes>
