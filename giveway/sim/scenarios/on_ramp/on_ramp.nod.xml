<nodes>
    <node id="M" x="0.00" y="0.00" type="priority"/>
    <node id="A" x="-300.00" y="0.00" type="dead_end"/>
    <node id="B" x="300.00" y="0.00" type="dead_end"/>
    <node id="R" x="-180.00" y="-45.00" type="dead_end"/>
</nodes>
